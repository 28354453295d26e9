"""``run_script``: a script run in the test process reports what a new Python would: its output,
its exit status, and the traceback of an exception it does not catch."""

import sys

from benchmark_script import run_script


def test_output_status_and_a_traceback_come_back_as_from_a_new_python(tmp_path):
    script = tmp_path / "script.py"
    script.write_text(
        "import sys\n"
        "print(sys.argv[1:])\n"
        "print('to stderr', file=sys.stderr)\n"
        "if sys.argv[1] == 'fail':\n"
        "    raise ValueError('deep inside')\n"
        "if sys.argv[1] == 'refuse':\n"
        "    sys.exit('refused: a message')\n"
        "sys.exit(int(sys.argv[1]))\n"
    )
    argv = list(sys.argv)
    done = run_script(str(script), 3)
    assert (done.returncode, done.stdout, done.stderr) == (3, "['3']\n", "to stderr\n")
    failed = run_script(str(script), "fail")
    assert failed.returncode == 1 and "Traceback" in failed.stderr
    assert failed.stderr.splitlines()[-1] == "ValueError: deep inside"
    refused = run_script(str(script), "refuse")
    assert refused.returncode == 1 and refused.stderr.splitlines()[-1] == "refused: a message"
    assert sys.argv == argv
