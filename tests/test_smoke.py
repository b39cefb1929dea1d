import mechc
from mechc.compiler import compile_text


def test_version():
    assert mechc.__version__
    assert compile_text("mechanism m { ground O = (0, 0) }").ok
