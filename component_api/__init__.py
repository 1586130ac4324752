"""What the co-simulation master and every component it steps agree on: the component
interface (``component_api.component``) and the errors a component raises
(``component_api.errors``).

It sits below both the orchestrator (which steps components) and hw_adapter (whose PMAC adapter
is one), so neither imports the other to know the interface. It holds no physics, no FMI and no
sockets.
"""
