"""The simulation API: :func:`simulate` (one instance) and :func:`integrate_ensemble` (a table)."""
