"""Every export on a full disk (issue 48): a real tmpfs of 64 KiB, filled so that only
``free`` bytes are left, then each export is tried: it raises an OSError naming the path it
could not write, and leaves the output folder exactly as it was (no partial file, no
temporary, no folder it made). Mounting needs root; elsewhere these tests skip, saying so."""
import os
import subprocess
import time
import uuid
from pathlib import Path

import pytest
from skatesim.backends.mjcf_export import write_mjcf
from skatesim.robots import load_robot
from skatesim.terrain import sinusoid_heightfield

from skatesim.description import Scene
from skatesim.envs.config import EnvConfig
from skatesim.urdf import write_urdf

SIZE = 64 * 1024
SHIPPED = "pretrained:straight_ss_mujoco_paper"


def _mount(folder: Path) -> bool:
    if os.geteuid() != 0:
        return False
    folder.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={SIZE}", "tmpfs", str(folder)], capture_output=True, check=False)
    return r.returncode == 0


@pytest.fixture
def full_disk(tmp_path):
    """A fresh 64 KiB tmpfs (one per test) and a function filling it to ``free`` bytes left."""
    mnt = tmp_path / f"tmpfs-{uuid.uuid4().hex[:6]}"
    if not _mount(mnt):
        pytest.skip("needs root and mount -t tmpfs (a real full filesystem); not available here")

    def fill(free: int = 0) -> Path:
        filler = mnt / "filler"
        try:
            with open(filler, "wb") as f:
                f.write(b"\0" * SIZE)
        except OSError:
            pass  # full: what it wrote stays
        st = os.statvfs(mnt)
        have = st.f_bavail * st.f_frsize
        if free:  # give back ``free`` bytes (rounded to the filesystem's pages)
            os.truncate(filler, max(filler.stat().st_size - free + have, 0))
        out = mnt / "out"
        out.mkdir(exist_ok=True)
        return out
    yield fill
    subprocess.run(["umount", "-l", str(mnt)], check=False)


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _mjcf(out: Path):
    robot = load_robot("simple")
    return write_mjcf(Scene(robot, terrain=sinusoid_heightfield(0.1, seed=0), dt=EnvConfig.dt,
                            decimation=EnvConfig.decimation), out / "scene")


def _urdf(out: Path):
    return write_urdf(load_robot("robosimian"), out / "robot" / "robosimian.urdf")


def _onnx(out: Path):
    from skatesim.train.deploy.onnx_export import export_onnx

    return export_onnx(SHIPPED, out / "p.onnx")


def _sweep_table(out: Path):
    from skatesim.train.evaluation.results import Record
    from skatesim.train.evaluation.sweep_table import write_sweep

    rec = Record("sweep", "p", "mujoco", "mujoco", "friction", 1.0,
                 {"episodes": 2, "mean_return": 1.0, "mean_forward_speed_mps": 0.5, "fell_rate": 0.0, "diverged": 0})
    return write_sweep(out / "sweep", [rec] * 40)


def _figure(out: Path):
    from skatesim.train.evaluation.amplitude import plot_amplitude_sweep

    rows = [{"backend": "mujoco", "system": s, "amplitude": a, "speed": 1.0, "speed_std": 0.1, "episodes": 2}
            for s in ("ss", "fs-cs") for a in (0.0, 0.1)]
    return plot_amplitude_sweep(rows, out / "amplitude.png")


def _video(out: Path):
    from skatesim.train.deploy.video import play

    return play(None, video=out / "gait.mp4", seconds=0.1, width=32, height=32)


EXPORTS = {"mjcf": _mjcf, "urdf": _urdf, "onnx": _onnx, "sweep-table": _sweep_table, "figure": _figure,
           "video": _video}


# (export, bytes left): the multi-file exports also with room for their first files, not the last
CASES = [("mjcf", 0), ("mjcf", 12 * 1024), ("urdf", 0), ("urdf", 12 * 1024), ("sweep-table", 0),
         ("sweep-table", 12 * 1024), ("figure", 0), ("onnx", 0), ("video", 0)]


@pytest.mark.parametrize("name, free", CASES, ids=[f"{n}-{f // 1024}KiB-left" for n, f in CASES])
def test_an_export_on_a_full_disk_leaves_the_folder_as_it_was(full_disk, name, free):
    out = full_disk(free)
    (out / "kept.txt").write_bytes(b"")  # something already there must stay, and nothing join it
    before = _listing(out)
    with pytest.raises(OSError) as e:
        EXPORTS[name](out)
    assert str(out) in str(e.value), e.value  # the error names the path it could not write
    assert _listing(out) == before


def test_the_exports_write_whole_files_where_there_is_room(tmp_path):
    scene = _mjcf(tmp_path)
    assert scene.is_file() and any(scene.parent.glob("*.bin"))
    assert _urdf(tmp_path).read_text().startswith("<?xml")
    assert not [p for p in tmp_path.rglob(".*.tmp")]


def test_a_full_disk_under_tensorboard_is_one_error_naming_the_event_file(full_disk, capfd):
    from skatesim.train.ppo.logger import quiet_writer_threads, tensorboard_errors
    from torch.utils.tensorboard import SummaryWriter

    out = full_disk(8 * 1024)
    quiet_writer_threads()

    class Holder:  # what tensorboard_errors reads of a logger
        writer = SummaryWriter(log_dir=str(out / "tb"), flush_secs=1)
        log_dir = str(out / "tb")
    out.parent.joinpath("filler2").write_bytes(b"")
    with pytest.raises(OSError) as e:
        for i in range(5000):
            with tensorboard_errors(Holder):
                Holder.writer.add_scalar("Loss/x", float(i), i)
            if i % 500 == 499:
                with open(out.parent / "filler2", "ab") as f:  # take what room is left
                    try:
                        f.write(b"\0" * SIZE)
                    except OSError:
                        pass
                time.sleep(1.1)  # the writer's thread flushes every second
    assert "events.out.tfevents" in str(e.value) and str(out / "tb") in str(e.value)
    assert "Traceback" not in capfd.readouterr().err
