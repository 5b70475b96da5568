from ._main import run

run()
