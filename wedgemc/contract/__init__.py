"""The contract every layer shares: enums, settings records (README, *Layout*).

Bottom layer: it imports nothing of wedgemc but :mod:`wedgemc.errors`.
"""
