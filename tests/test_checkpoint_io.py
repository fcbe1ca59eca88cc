"""Bad checkpoint files are one clear error naming the file, for every loader and the CLI."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from when2ask_manip.cli import main
from when2ask_manip.mediator.checkpoint import load_asking_policy
from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import load_skill_policy


def _bad_files(tmp_path) -> dict:
    shipped = shipped_skill_checkpoint("place").read_bytes()
    files = {"empty.pt": b"", "truncated.pt": shipped[: len(shipped) // 3],
             "random.pt": np.random.default_rng(0).bytes(4096), "text.pt": b'{"a": 1}'}
    out = {}
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
        out[name] = tmp_path / name
    torch.save([1, 2, 3], tmp_path / "list.pt")
    torch.save({"kind": "something_else", "format_version": 1}, tmp_path / "other.pt")
    out["list.pt"], out["other.pt"] = tmp_path / "list.pt", tmp_path / "other.pt"
    return out


@pytest.mark.parametrize("loader", [load_skill_policy, load_asking_policy])
def test_each_bad_file_is_a_value_error_naming_it(tmp_path, loader):
    for name, path in _bad_files(tmp_path).items():
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            loader(path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        loader(tmp_path / "missing.pt")
    with pytest.raises(FileNotFoundError, match="is a directory"):
        loader(tmp_path)


def test_the_cli_prints_one_line(tmp_path, capsys):
    path = _bad_files(tmp_path)["truncated.pt"]
    assert main(["eval-skill", "--skill", "place", "--checkpoint", str(path),
                 "--episodes", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truncated.pt" in err[0] and "not a readable skill" in err[0]
