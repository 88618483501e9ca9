"""The documents say what the code does: the README's Python runs as written, and every flag
a document's shell commands give a project command is one that command takes."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md')),
             *sorted(ROOT.glob('policies/*/README.md'))]
COMMANDS = {'twin': 'quad_sim.ros.twin', 'replay': 'quad_sim.ros.replay',
            'report': 'quad_sim.ros.report', 'reindex': 'quad_sim.ros.reindex',
            'quad_train': 'quad_train.cli'}
"""The project's commands, by the module that runs each (``python -m``)."""
BLOCK = re.compile(r'^```(\w*)\n(.*?)^```', re.M | re.S)


def blocks(document: Path, *languages: str) -> list[str]:
    return [code for lang, code in BLOCK.findall(document.read_text()) if lang in languages]


def uses(document: Path) -> list[tuple[str, str | None, set[str]]]:
    """Each project command its shell blocks run: (command, subcommand, the flags given)."""
    found = []
    for code in blocks(document, 'bash', 'sh'):
        for line in code.replace('\\\n', ' ').splitlines():
            words = line.split('#')[0].split()
            if words[:3] == ['ros2', 'run', 'quad_sim']:
                words = words[3:]
            if not words or words[0] not in COMMANDS:
                continue
            sub = words[1] if words[0] == 'quad_train' and len(words) > 1 else None
            flags = {w.split('=')[0] for w in words if re.fullmatch(r'--[a-z][a-z-]*(=.*)?', w)}
            found.append((words[0], sub, flags))
    return found


def test_the_readmes_python_runs_as_written(monkeypatch):
    monkeypatch.chdir(ROOT)
    code = blocks(ROOT / 'README.md', 'python')
    assert len(code) >= 2
    for k, block in enumerate(code):
        exec(compile(block, f'README.md python block {k}', 'exec'), {})  # noqa: S102


@pytest.mark.expensive
def test_every_flag_the_documents_give_a_command_is_in_its_help():
    wanted: dict[tuple[str, str | None], set[str]] = {}
    for document in DOCUMENTS:
        for command, sub, flags in uses(document):
            wanted.setdefault((command, sub), set()).update(flags)
    assert ('twin', None) in wanted and ('quad_train', 'train') in wanted
    for (command, sub), flags in sorted(wanted.items(), key=str):
        run = subprocess.run([sys.executable, '-m', COMMANDS[command], *([sub] if sub else []),
                              '--help'], capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, (command, sub, run.stderr)
        known = set(re.findall(r'--[a-z][a-z-]*', run.stdout))
        assert flags <= known, (command, sub, sorted(flags - known))
