"""Figures and animations (matplotlib is imported only in this subpackage).

matplotlib is imported here, once, with stopping signals held (:func:`fieldassembly.interrupts.
deferred_signals`): its import runs third-party code that catches every exception around optional imports,
and a KeyboardInterrupt raised there by a signal was swallowed and left matplotlib half set up (a later
figure failed with "Invalid affine transformation matrix", exit 3). A signal during the import acts once it
is over.
"""

from fieldassembly.interrupts import deferred_signals

with deferred_signals():
    import matplotlib.animation  # noqa: F401
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import matplotlib.patches  # noqa: F401
    import matplotlib.path  # noqa: F401
