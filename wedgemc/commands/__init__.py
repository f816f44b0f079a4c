"""Bodies of the command-line commands (``wedgemc orbit``, ``wedgemc continue``), called by :mod:`wedgemc.cli`."""
