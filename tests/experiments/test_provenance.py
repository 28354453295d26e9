"""Where a sweep ran, as its report names it."""

import os
import re

from nnpolicy.experiments import provenance


def test_the_machine_line_names_the_cpu_and_its_widest_vector_instructions():
    line = provenance.machine()
    assert f"{os.cpu_count()} CPUs" in line and "Python " in line
    assert re.search(r"\((AVX-512|AVX2|SVE|NEON|no AVX2|vector instructions unknown)\)", line)


def test_the_widest_vector_instructions_are_read_from_the_cpu_flags(tmp_path):
    x86 = tmp_path / "x86"
    x86.write_text("model name\t: Some Xeon\nflags\t\t: fpu sse2 avx avx2 avx512f avx512bw\n")
    assert provenance._cpu(str(x86)) == ("Some Xeon", "AVX-512")
    x86.write_text("model name\t: AMD EPYC\nflags\t\t: fpu sse2 avx avx2\n")
    assert provenance._cpu(str(x86)) == ("AMD EPYC", "AVX2")
    arm = tmp_path / "arm"
    arm.write_text("processor\t: 0\nFeatures\t: fp asimd evtstrm\n")
    assert provenance._cpu(str(arm))[1] == "NEON"
    assert provenance._cpu(str(tmp_path / "missing"))[1] == "vector instructions unknown"
