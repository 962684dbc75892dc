"""esper Processors, one per step of the tick; their order is ``systems.order.PRIORITY``."""
