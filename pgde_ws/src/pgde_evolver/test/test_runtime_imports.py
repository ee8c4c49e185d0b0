"""The evolver's runtime stays apart from the lab: no module of it imports pgde_bench, and importing
them all loads no torch (the generator runs in a node of its own) and none of the lab."""

import re
import subprocess
import sys
from pathlib import Path

import pgde_evolver

MODULES = sorted(p.stem for p in Path(pgde_evolver.__file__).parent.glob('*.py') if p.stem != '__init__')


def test_no_runtime_module_imports_the_lab():
    for name in MODULES:  # also a lazy import inside a function
        source = (Path(pgde_evolver.__file__).parent / f'{name}.py').read_text()
        assert not re.search(r'^\s*(from|import)\s+pgde_bench\b', source, re.MULTILINE), \
            f'pgde_evolver.{name} imports the lab'


def test_importing_the_runtime_loads_neither_torch_nor_the_lab():
    imports = '; '.join(f'import pgde_evolver.{name}' for name in MODULES)
    code = f"import sys; {imports}; print(sorted(m for m in ('torch', 'pgde_bench') if m in sys.modules))"
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == '[]'
