"""Which SIMD kernels numpy and its OpenBLAS run here, for the test report's header and
`make test-avx2` (tolerances must hold on every path: AVX-512 and AVX2 round differently).

Run as a script it prints that line and fails if NPY_DISABLE_CPU_FEATURES or
OPENBLAS_CORETYPE asked for something that did not happen: numpy only warns about a
feature name it does not know, and OpenBLAS falls back silently.
"""

import ctypes
import os
import sys
from pathlib import Path

import numpy as np
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__


def openblas_core():
    """The kernel set numpy's bundled OpenBLAS chose (None where it cannot be asked)."""
    for library in sorted((Path(np.__file__).parent.parent / 'numpy.libs').glob('*openblas*')):
        blas = ctypes.CDLL(str(library))
        for name in ('scipy_openblas_get_corename64_', 'openblas_get_corename64_',
                     'openblas_get_corename'):
            function = getattr(blas, name, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                return function().decode()
    return None


def numpy_targets():
    """numpy's dispatch targets that run here (the rest are absent or disabled)."""
    return [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]


def describe():
    return (f'numpy {np.__version__} SIMD targets: {" ".join(numpy_targets()) or "baseline"}'
            f' of {" ".join(__cpu_dispatch__)}; OpenBLAS core: {openblas_core() or "unknown"}')


def unmet():
    """What the environment asked for and did not get."""
    problems = []
    for name in os.environ.get('NPY_DISABLE_CPU_FEATURES', '').replace(',', ' ').split():
        if name not in __cpu_dispatch__:
            problems.append(f'numpy {np.__version__} has no dispatch target {name}')
        elif __cpu_features__.get(name):
            problems.append(f'numpy still runs {name}')
    wanted, core = os.environ.get('OPENBLAS_CORETYPE'), openblas_core()
    if wanted and core and wanted.lower() != core.lower():
        problems.append(f'OpenBLAS runs {core}, not {wanted}')
    return problems


if __name__ == '__main__':
    print(describe())
    for problem in unmet():
        print(f'dispatch: {problem}', file=sys.stderr)
    sys.exit(1 if unmet() else 0)
