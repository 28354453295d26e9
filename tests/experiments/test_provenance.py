"""Where a sweep ran, as its report names it."""

import os
import re

from nnpolicy.experiments import provenance


def test_the_machine_line_names_the_cpu_and_the_instructions_faiss_runs():
    line = provenance.machine()
    assert f"{os.cpu_count()} CPUs" in line and "Python " in line
    assert re.search(r"faiss (AVX|NEON|SVE|generic)", line), line
