"""Robot and scene files shipped with jaxpivot (data only; installed as ``jaxpivot.robots``).

Read them through :mod:`jaxpivot.resources`, which honours ``$JAXPIVOT_ROBOTS``.
"""
