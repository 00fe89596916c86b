"""Robustness studies at scale: study files, a Dask runner, Parquet results, reports.

A study runs one case per core: the BLAS of numpy and scipy gets one thread here (unless the
environment says otherwise), as Dask's nanny gives its workers. Its default, a thread per core,
kept the second core spinning after the planner's small matrix products (0.19 s of CPU a case,
on top of the case's 1.2 s) and let a serial baseline borrow a core. (Effective when this
package is imported before numpy, as its command and the benchmarks do.)
"""

import os

for _name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_name, '1')
