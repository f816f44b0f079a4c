"""The kernel writes its records in the contract's layout (the classifier reads them by name)."""

from wedgemc.contract import records as R
from wedgemc.contract import status, tolerances
from wedgemc.engine import layout
from wedgemc.engine.runtime import ensure_taichi


def test_kernel_record_columns_are_the_contracts():
    ensure_taichi("cpu")
    from wedgemc.engine import kernels

    assert (kernels.FREE, kernels.STICK, kernels.STUCK) == tuple(status.Mode)
    assert kernels.PENDING == R.KERNEL_LABEL_PENDING
    assert (kernels.EV_IMPACT, kernels.EV_CAPTURE, kernels.EV_ZERO_VELOCITY, kernels.EV_RELEASE,
            kernels.EV_SEPARATION) == tuple(status.EventKind)
    assert (kernels.START_INITIAL, kernels.START_IMPACT, kernels.START_CAPTURE, kernels.START_SEPARATION,
            kernels.START_ZERO_VELOCITY, kernels.START_RELEASE) == tuple(R.StartKind)
    flags = {flag: getattr(kernels, f"FLAG_{flag.name}") for flag in R.KernelFlag}
    assert all(value == flag for flag, value in flags.items()) and kernels.N_FLAGS == R.N_FLAGS
    accumulators = {acc: getattr(kernels, f"ACC_{acc.name}") for acc in R.Accumulator}
    assert all(value == acc for acc, value in accumulators.items()) and kernels.N_ACC == R.N_ACCUMULATORS
    assert tuple(kernels.EVENT_FIELDS) == R.EVENT_FIELDS
    assert kernels.CLOSING_PERIODS == tolerances.CLOSING_PERIODS
    # Taichi folds module-level plain ints into the kernel as constants.
    codes = [name for name in dir(kernels) if name.split("_")[0] in ("EV", "START", "FLAG", "ACC", "END", "N")]
    codes += ["FREE", "STICK", "STUCK", "PENDING", "CLOSING_PERIODS"]
    assert all(type(getattr(kernels, name)) is int for name in codes), codes


def test_host_packing_uses_the_contract_tolerances():
    assert layout.EVENT_EPS == tolerances.EVENT_EPS
    assert layout.DIVERGENCE_BOUND == tolerances.DIVERGENCE_BOUND
    assert layout.CONTACT_TOL == tolerances.CONTACT_TOL


def test_mapping_packing_round_trips():
    import numpy as np

    periods, labels = np.arange(-1, 30), np.arange(31) % R.N_LABELS
    packed = R.pack_mapping(periods, labels)
    assert (R.mapping_period(packed) == periods).all() and (R.mapping_label(packed) == labels).all()
    assert R.KERNEL_LABEL_PENDING < R.PACK_BASE
