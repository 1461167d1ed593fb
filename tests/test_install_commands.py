"""The install commands a user copies and the one CI runs stay in step, and install the
pinned versions: .ci/run runs exactly the README's test command, both README commands
install through constraints.txt, and constraints.txt pins every declared dependency at a
version its lower bound in pyproject.toml admits."""
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INSTALL = "python3 -m venv .venv && . .venv/bin/activate && pip install -c constraints.txt "


def readme_commands():
    return [line.strip() for line in (ROOT / "README.md").read_text().splitlines()
            if line.strip().startswith("python3 -m venv")]


def version(text):
    return tuple(int(x) for x in re.findall(r"\d+", text)[:3])


def test_ci_runs_the_readme_test_command():
    run, test = readme_commands()[:2]
    assert run.startswith(INSTALL + ". && hybrid run ")
    assert test == INSTALL + '".[test]" && pytest'
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line and not line.startswith(("#", "set ", "cd "))]
    assert ci == [test]


def test_constraints_pin_every_declared_dependency():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project["dependencies"] + project["optional-dependencies"]["test"]
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, pinned = line.partition("==")
            pins[name.lower().replace("_", "-")] = pinned
    assert "hybrid" not in pins
    for requirement in declared:
        name, _, bound = requirement.partition(">=")
        assert bound, f"{requirement}: every dependency needs a lower bound"
        key = name.lower().replace("_", "-")
        assert key in pins, f"{name} is declared but not pinned in constraints.txt"
        assert version(pins[key]) >= version(bound), (name, pins[key], bound)
