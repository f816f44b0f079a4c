"""Execution backends of ``wedgemc study``: where shards run (the Dask backend, imported lazily)."""
