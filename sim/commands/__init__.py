"""Sub-commands of ``crowdface``; each module has ``register(subparsers)``."""
