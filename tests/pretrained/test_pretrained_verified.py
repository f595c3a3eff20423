"""Shipped policies are verified when read, not trusted: every manifest records its policy.pt's
sha256, and a changed, replaced, truncated or hostile policy.pt, or a manifest that is not a
JSON object or is cut short, is one PretrainedError line naming the file, everywhere a
``pretrained:NAME`` is read. Tests tamper with copies in a temporary root, never the package."""
import json
import os
import pickle
import shutil
import subprocess
import sys

import numpy as np
import pytest

from skatesim import pretrained
from skatesim.train.runs.checkpoints import load_checkpoint

NAME = "straight_ss_mujoco_paper"
OTHER = "straight_fs-cs_mujoco_paper"


@pytest.fixture
def root(tmp_path, monkeypatch):
    """A copy of two shipped policies as the pretrained root: the folder of NAME."""
    for n in (NAME, OTHER):
        shutil.copytree(pretrained.folder(n), tmp_path / n)
    monkeypatch.setattr(pretrained, "ROOT", tmp_path)
    return tmp_path / NAME


def _one_line_naming(exc, path) -> None:
    msg = str(exc.value)
    assert isinstance(exc.value, pretrained.PretrainedError) and isinstance(exc.value, ValueError)
    assert f"'{path}'" in msg and "\n" not in msg, msg


def _set_hash(folder) -> None:
    """Record the folder's current policy.pt in its manifest (as a tamperer who also edits it would)."""
    pretrained.record_weights_hash(folder.name)


def test_every_shipped_manifest_records_its_weights_hash():
    for n in pretrained.names():
        m = pretrained.manifest(n)
        assert m[pretrained.WEIGHTS_HASH] == pretrained.file_sha256(pretrained.folder(n) / "policy.pt"), n
        assert len(pretrained.verified_weights(n)) == (pretrained.folder(n) / "policy.pt").stat().st_size


def test_a_flipped_byte_anywhere_in_policy_pt_is_refused_naming_it(root):
    weights = root / "policy.pt"
    data = weights.read_bytes()
    for offset in np.linspace(0, len(data) - 1, 12).astype(int):
        bad = bytearray(data)
        bad[offset] ^= 0x01
        weights.write_bytes(bytes(bad))
        for load in (pretrained.checkpoint_dict, lambda n: load_checkpoint(pretrained.PREFIX + n)):
            with pytest.raises(pretrained.PretrainedError, match="differs from the .* its manifest records") as e:
                load(NAME)
            _one_line_naming(e, weights)
    weights.write_bytes(data)
    iteration = pretrained.manifest(NAME)["checkpoint_meta"]["iteration"]
    assert load_checkpoint(pretrained.PREFIX + NAME)["iter"] == iteration


def test_another_valid_policy_dropped_in_is_refused(root):
    shutil.copyfile(root.parent / OTHER / "policy.pt", root / "policy.pt")
    with pytest.raises(pretrained.PretrainedError, match=f"is not shipped policy '{NAME}'") as e:
        pretrained.checkpoint_dict(NAME)
    _one_line_naming(e, root / "policy.pt")


class _Payload:
    def __reduce__(self):
        return (os.system, ("touch PAYLOAD_RAN",))


@pytest.mark.parametrize("content", ["pickle payload", "truncated", "empty", "a list"])
def test_unreadable_weights_whose_hash_was_recorded_are_refused_unrun(root, content, monkeypatch):
    """Even with the manifest edited to match, the bytes reach torch only as plain data."""
    import torch

    weights = root / "policy.pt"
    monkeypatch.chdir(root)
    if content == "pickle payload":
        weights.write_bytes(pickle.dumps({"actor_state_dict": _Payload()}))
    elif content == "truncated":
        weights.write_bytes(weights.read_bytes()[:1000])
    elif content == "empty":
        weights.write_bytes(b"")
    else:
        torch.save([1, 2], weights)
    _set_hash(root)
    with pytest.raises(pretrained.PretrainedError) as e:
        load_checkpoint(pretrained.PREFIX + NAME)
    _one_line_naming(e, weights)
    assert not (root / "PAYLOAD_RAN").exists()


@pytest.mark.parametrize("content", ["[]", "truncated", "not utf-8", "no weights hash", "no checkpoint_meta",
                                     "expects without env_config"])
def test_a_bad_manifest_is_refused_naming_it(root, content):
    path = root / "manifest.json"
    text = path.read_text()
    m = json.loads(text)
    if content == "[]":
        path.write_text("[]")
    elif content == "truncated":
        path.write_text(text[:len(text) // 2])
    elif content == "not utf-8":
        path.write_bytes(b"\xff\xfe" + text.encode())
    elif content == "no weights hash":
        del m[pretrained.WEIGHTS_HASH]
        path.write_text(json.dumps(m))
    elif content == "no checkpoint_meta":
        del m["checkpoint_meta"]
        path.write_text(json.dumps(m))
    else:
        del m["expects"]["env_config"]
        path.write_text(json.dumps(m))
    with pytest.raises(pretrained.PretrainedError) as e:
        load_checkpoint(pretrained.PREFIX + NAME)
    _one_line_naming(e, path)
    if content == "no weights hash":
        assert f"skatesim pretrained hash {NAME} --write" in str(e.value)


def _cli(*argv, env_root) -> subprocess.CompletedProcess:
    env = dict(os.environ, SKATESIM_PRETRAINED_DIR=str(env_root))
    entry = "import sys; from skatesim.cli import main; sys.exit(main())"  # what the console script runs
    return subprocess.run([sys.executable, "-c", entry, *map(str, argv)], capture_output=True, text=True,
                          env=env, timeout=300)


def test_eval_of_a_tampered_shipped_policy_is_one_line_exit_2(root):
    shutil.copyfile(root.parent / OTHER / "policy.pt", root / "policy.pt")
    res = _cli("eval", "--checkpoint", f"pretrained:{NAME}", "--episodes", "1", env_root=root.parent)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert str(root / "policy.pt") in res.stderr and "its manifest records" in res.stderr


def _run(argv, capsys) -> tuple[int, str]:
    from skatesim.cli import main

    rc = main(argv)
    return rc, capsys.readouterr().out


def test_pretrained_check_and_hash_report_a_changed_policy_pt(root, capsys):
    shutil.copyfile(root.parent / OTHER / "policy.pt", root / "policy.pt")
    rc, out = _run(["pretrained", "check", NAME], capsys)  # refused before any figure is measured
    assert rc == 1 and out.startswith(f"FAIL {NAME}: checkpoint '{root / 'policy.pt'}'")
    assert "its manifest records" in out
    rc, out = _run(["pretrained", "hash"], capsys)
    assert rc == 1 and f"{NAME}: policy.pt sha256" in out and "MISMATCH" in out and f"{OTHER}: " in out
    rc, out = _run(["pretrained", "hash", NAME, "--write"], capsys)
    assert rc == 0 and "recorded (was " in out
    rc, out = _run(["pretrained", "hash"], capsys)
    assert rc == 0 and out.count(" ok") == 2
    assert pretrained.checkpoint_dict(NAME)["infos"]["skatesim"]["system"] == "ss"  # what the file now is


def test_recording_the_hash_keeps_the_manifest_layout(root):
    path = root / "manifest.json"
    before = path.read_text()
    pretrained.record_weights_hash(NAME)
    assert path.read_text() == before  # the shipped manifest already records this file's hash
    m = json.loads(before)
    del m[pretrained.WEIGHTS_HASH]
    path.write_text(json.dumps(m, indent=1) + "\n")
    pretrained.record_weights_hash(NAME)
    assert path.read_text() == before
