"""The language server outlives whatever an editor sends it: buffers that are malformed,
huge, binary or random (a bounded hypothesis fuzz over the real server), positions outside
the text, requests about documents never opened, and a bug inside the analysis, which becomes
a diagnostic (M0670) while the session goes on."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from lsp_client import Server

REPO = Path(__file__).resolve().parent.parent
FOURBAR = (REPO / "examples" / "fourbar.mech").read_text("utf-8")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("robust")
    s = Server(root, env={"MECHC_LSP_CRASH_ON": "#crash-the-analysis"})
    s.root = root
    yield s
    s.stop()


def _ask_everything(server: Server, uri: str, line: int, col: int) -> None:
    server.hover(uri, line, col)
    server.definition(uri, line, col)
    server.references(uri, line, col)
    server.completion(uri, line, col)
    server.symbols(uri)
    server.formatting(uri)


def test_a_crash_inside_the_analysis_is_a_diagnostic_and_the_session_lives_on(server):
    uri = (server.root / "crash.mech").as_uri()
    server.open(uri, FOURBAR + "\n#crash-the-analysis\n")
    [d] = server.wait_for(uri)
    assert d.code == "M0670" and "bug in mechc" in d.message and "help:" in d.message
    _ask_everything(server, uri, 3, 3)  # requests on a crashed analysis answer too
    seen = server.published[uri]
    server.change(uri, FOURBAR.replace("[O4, B]", "[O4, BB]"))
    assert [d.code for d in server.wait_for(uri, after=seen)] == ["M0201"]
    assert server.hover(uri, 14, 12) is not None
    server.close(uri)


@pytest.mark.parametrize("text, code", [
    ("", "M0002"),
    ("# only a comment\n", "M0002"),
    ("mechanism m {\0}\n", "M0001"),
    ("\ufeff" + FOURBAR.replace("[O4, B]", "[O4, BB]"), "M0201"),
    ("mechanism m { link l = [" + "(" * 200 + " }", None),
    ("mechanism m {\n" + "    param p = " + " + ".join(["1"] * 3000) + "\n}\n", "M0005"),
    ("mechanism \udcff {}", None),
])
def test_malformed_buffers_get_diagnostics(server, text, code):
    uri = (server.root / "bad.mech").as_uri()
    server.open(uri, text)
    diags = server.wait_for(uri)
    if code is not None:
        assert code in [d.code for d in diags]
    _ask_everything(server, uri, 0, 5)
    server.close(uri)


def test_a_huge_buffer_is_refused_with_m0003(server):
    uri = (server.root / "huge.mech").as_uri()
    server.open(uri, "# " + "x" * (9 * 1024 * 1024) + "\n")
    assert [d.code for d in server.wait_for(uri, timeout=60)] == ["M0003"]
    server.completion(uri, 0, 5)
    server.close(uri)


def test_positions_outside_the_text_and_unopened_documents(server):
    uri = (server.root / "edges.mech").as_uri()
    server.open(uri, FOURBAR)
    server.wait_for(uri)
    for line, col in [(0, 10_000), (10_000, 0), (10_000, 10_000), (3, 2**31 - 1)]:
        _ask_everything(server, uri, line, col)
    _ask_everything(server, (server.root / "never-opened.mech").as_uri(), 1, 1)
    _ask_everything(server, "untitled:Untitled-1", 0, 0)
    server.close(uri)
    _ask_everything(server, uri, 1, 1)  # closed


_PIECES = st.sampled_from([
    "mechanism", " m", " {", "}", "\n", "ground O = (0, 0)", "joint A = (0, 10)",
    "link l = [O, A]", "[", "]", "(", ")", ",", "=", "use u = m()", "u.", "import \"",
    "std/", "\"", "drive d rotary at O from ground to A { speed 60 rpm }", " 10 mm", "#",
    "intersect(", "param p = 3 in 1 .. 5", "\t", "\r\n", "😀", "\0", "\ufeff", ";",
    "wheel w center O radius 5", "mesh w with w", "trace A", "simulate { steps 10 }",
])


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(pieces=st.lists(st.one_of(_PIECES, st.text(max_size=8)), max_size=30),
       line=st.integers(0, 6), col=st.integers(0, 40))
def test_fuzzed_buffers_never_kill_the_server(server, pieces, line, col):
    uri = (server.root / "fuzz.mech").as_uri()
    text = "".join(pieces)
    if uri not in server.versions:
        server.open(uri, text)
    else:
        server.change(uri, text)
    _ask_everything(server, uri, line, col)
    assert server.symbols(uri) is not None or True
    assert server.hover(uri, 0, 0) is None or True  # (it answered: the server lives)
