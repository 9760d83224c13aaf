"""The README's examples stay true: its Python runs, its commands and files exist."""

from __future__ import annotations

import re
import shlex

import pytest

from shared_data import DATA, ROOT

README = (ROOT / "README.md").read_text()


@pytest.mark.realdata
def test_readme_python_runs(tmp_path, monkeypatch):
    if not (DATA / "horse_gallop" / "obj").exists():
        pytest.skip(f"real data not found at {DATA} (the README example reads the horse gallop)")
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks, "README has no python example"
    monkeypatch.chdir(tmp_path)
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    (tmp_path / "out").mkdir()
    code = "\n".join(blocks).replace("../shared/data", str(DATA))
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["r"].energies[-1] < namespace["r"].energies[0]
    assert (tmp_path / "out" / "horse_edited.npz").exists()


def test_readme_commands_exist_and_name_real_files():
    from meshseq.cli.app import app

    import typer.main

    commands = set(typer.main.get_command(app).commands)
    block = re.search(r"## Use\n\n```sh\n(.*?)```", README, re.S).group(1)
    lines = [l.split("#")[0].strip() for l in block.splitlines() if l.strip().startswith("meshseq ")]
    assert len(lines) >= 6
    for line in lines:
        words = shlex.split(line)
        assert words[1] in commands, f"README runs 'meshseq {words[1]}', which is no command"
        for w in words[2:]:
            if w.startswith("examples/"):
                assert (ROOT / w).exists(), f"README names {w}, which does not exist"


def test_readme_states_the_patent_and_the_set_up():
    assert "7,843,456" in README and "Microsoft" in README
    assert "make demo" in README and "make test" in README
