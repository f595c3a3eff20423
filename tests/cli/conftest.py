"""What the CLI tests share: a command that must be refused in one line with exit status 2."""
import pytest

from skatesim.cli import main


@pytest.fixture
def refused(capsys):
    """Runs ``skatesim ARGV``, asserts it exits 2 with one line on stderr, and returns that line."""
    def run(argv) -> str:
        with pytest.raises(SystemExit) as e:
            main(argv)
        err = capsys.readouterr().err.strip()
        assert e.value.code == 2 and len(err.splitlines()) == 1, err
        return err
    return run
