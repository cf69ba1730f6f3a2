"""The application layer: the jobs the command line runs (compute, write, plot), the figures and the
viewer page (matplotlib is imported only in :mod:`~fieldassembly.app.viz`), and the command line itself.
"""
