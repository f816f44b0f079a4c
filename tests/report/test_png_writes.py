"""PNG writes in the background (:func:`wedgemc.report.style.png_writes_in_background`): the same
files as a direct save, all on disk when the block ends, and a failed write is not lost."""

from __future__ import annotations

import numpy as np
import pytest

from wedgemc.report import style


def draw(seed: int):
    fig = style.new_figure(4.0, 3.0)
    ax = fig.subplots()
    style.style_axes(ax)
    rng = np.random.default_rng(seed)
    ax.scatter(rng.random(200), rng.random(200), c=rng.random(200), s=8)
    ax.set_title(r"$\tan\theta = \mu$ and text")
    fig.suptitle("a figure")
    return fig


def test_background_writes_give_the_same_files_and_finish_with_the_block(tmp_path):
    direct = [style.save_figure(draw(seed), tmp_path / "direct" / f"f{seed}.png") for seed in range(3)]
    with style.png_writes_in_background():
        later = [style.save_figure(draw(seed), tmp_path / "later" / f"f{seed}.png") for seed in range(3)]
        with style.png_writes_in_background():  # nested: the outer block owns the writes
            later.append(style.save_figure(draw(3), tmp_path / "later" / "f3.png"))
    direct.append(style.save_figure(draw(3), tmp_path / "direct" / "f3.png"))
    for a, b in zip(direct, later):
        assert b.read_bytes() == a.read_bytes()  # pixels and PNG metadata (dpi, Software)


def test_a_failed_background_write_is_raised_when_the_block_ends(tmp_path):
    blocked = tmp_path / "taken.png"
    blocked.mkdir()  # a folder where the file should go: the write fails in the background thread
    with pytest.raises(OSError):
        with style.png_writes_in_background():
            style.save_figure(draw(0), blocked)
            style.save_figure(draw(1), tmp_path / "fine.png")
    assert (tmp_path / "fine.png").stat().st_size > 0  # the other writes still finished
