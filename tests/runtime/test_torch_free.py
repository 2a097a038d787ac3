import subprocess
import sys


def test_runtime_and_cli_do_not_import_torch():
    code = (
        "import sys, bislim6d.runtime, bislim6d.runtime.cli\n"
        "from bislim6d.runtime.commands import predict, evaluate, benchmark, info, show, labels\n"
        "from bislim6d.runtime import estimator, evaluation, metrics, benchmark\n"
        "from bislim6d.runtime.cli import cli\n"
        "cli.main(['--help'], standalone_mode=False)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
