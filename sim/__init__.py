"""crowdface: behavioural facial animation for crowds (Serra, Orvalho, Cosker, MIG 2016)."""

__version__ = "0.1.0"
