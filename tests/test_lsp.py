"""`mechc lsp` driven over stdio by a real LSP client (pygls's), as an editor drives it:
diagnostics as `mechc check` gives them (and cleared when fixed), hover, definition and
references across files and into `std/`, completion, rename over a library, symbols,
formatting, and a server that outlives every bad buffer and a crash inside its analysis."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from lsp_client import Server, position
from lsprotocol import types

REPO = Path(__file__).resolve().parent.parent
FOURBAR = (REPO / "examples" / "fourbar.mech").read_text("utf-8")
LOCKUP = (REPO / "tests" / "diagnostics" / "simulation" / "m0601_crank_cannot_turn.mech"
          ).read_text("utf-8")

USER = """\
import "lib.mech"

mechanism machine {
    ground G1 = (0, 72)
    ground G2 = (200, 72)
    use four = crank_rocker()
    joint  E  = four.O4 + (four.B - four.O4) * 1.6
    joint  S  = intersect(circle(E, 50 mm), line(G1, G2), near E + (50 mm, 0 mm))

    link rocker_ext = [four.O4, four.B, E]
    link tie        = [E, S]
    slot guide on ground from G1 to G2 carries S

    drive motor rotary at four.O2 from ground to four.A { speed 60 rpm }
    trace E, S
}
"""


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("library")
    shutil.copy(REPO / "stdlib" / "fourbar.mech", root / "lib.mech")
    (root / "machine.mech").write_text(USER, encoding="utf-8")
    (root / "fourbar.mech").write_text(FOURBAR, encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def server(library):
    s = Server(library)
    yield s
    s.stop()


def _codes(diags) -> list[str]:
    return [d.code for d in diags]


def test_the_server_says_what_it_can_do(server):
    caps = server.init.capabilities
    assert caps.hover_provider and caps.definition_provider and caps.references_provider
    assert caps.completion_provider is not None and caps.rename_provider
    assert caps.document_symbol_provider and caps.document_formatting_provider
    assert server.init.server_info.name == "mechc"


def test_an_unknown_point_is_m0201_at_its_place_and_clears_when_fixed(server, library):
    uri = (library / "fourbar.mech").as_uri()
    broken = FOURBAR.replace("[O4, B]", "[O4, BB]")
    server.open(uri, broken)
    diags = server.wait_for(uri)
    assert _codes(diags) == ["M0201"]
    d = diags[0]
    line, col = position(broken, "BB")
    assert (d.range.start.line, d.range.start.character) == (line, col)
    assert (d.range.end.line, d.range.end.character) == (line, col + 2)
    assert d.message.startswith("unknown point `BB`") and "help: did you mean `B`?" in d.message
    assert d.severity == 1 and d.source == "mechc"
    seen = server.published[uri]
    server.change(uri, FOURBAR)
    assert server.wait_for(uri, lambda ds: not ds, after=seen) == []
    server.close(uri)


def test_a_lock_up_is_reported_as_check_reports_it(server, library):
    uri = (library / "lockup.mech").as_uri()
    server.open(uri, LOCKUP)
    diags = server.wait_for(uri, lambda ds: "M0601" in _codes(ds))
    d = next(d for d in diags if d.code == "M0601")
    assert "help:" in d.message
    server.close(uri)


def test_hover_and_definition_on_a_point_of_a_part_in_another_file(server, library):
    uri = (library / "machine.mech").as_uri()
    server.open(uri, USER)
    assert server.wait_for(uri) == []
    line, col = position(USER, "four.B", 1, 5)
    hover = server.hover(uri, line, col)
    assert hover is not None
    text = hover.contents.value
    assert "joint  B" in text or "joint B" in text
    assert "sketched at (" in text and "lib.mech" in text
    [loc] = server.definition(uri, line, col)
    assert loc.uri == (library / "lib.mech").as_uri()
    lib = (library / "lib.mech").read_text("utf-8")
    at = lib.index("joint  B") if "joint  B" in lib else lib.index("joint B")
    decl_line = lib.count("\n", 0, at)
    assert loc.range.start.line == decl_line
    # the part's name goes to its mechanism, the import to its file
    line, col = position(USER, "crank_rocker()", 1, 3)
    [loc] = server.definition(uri, line, col)
    assert loc.uri.endswith("lib.mech")
    assert lib.splitlines()[loc.range.start.line].startswith("mechanism crank_rocker")
    [loc] = server.definition(uri, 0, 10)
    assert loc.uri.endswith("lib.mech") and loc.range.start.line == 0


def test_hover_shows_lengths_params_and_the_dof(server, library):
    uri = (library / "machine.mech").as_uri()
    server.open(uri, USER)
    server.wait_for(uri)
    value = server.hover(uri, *position(USER, "link tie", 1, 6)).contents.value
    assert "`E`–`S`: 50 mm" in value
    value = server.hover(uri, *position(USER, "mechanism machine", 1, 12)).contents.value
    assert "DOF 1, 1 drive: well constrained" in value
    value = server.hover(uri, *position(USER, "crank_rocker()", 1, 2)).contents.value
    assert "Crank-rocker" in value  # the part's documentation, from its comment
    furi = (library / "fourbar.mech").as_uri()
    server.open(furi, FOURBAR)
    server.wait_for(furi)
    # a measure: its statement and its unit, from where it is used too
    value = server.hover(furi, *position(FOURBAR, "measure mu", 1, 9)).contents.value
    assert "angle(coupler, rocker)" in value and "a measure, in rad" in value


def test_std_definitions_resolve_into_the_standard_library(server, library):
    uri = (library / "std_user.mech").as_uri()
    text = (REPO / "examples" / "uses_std.mech").read_text("utf-8")
    server.open(uri, text)
    assert server.wait_for(uri) == []
    body = text.index("mechanism rocker_slider")
    at = text.index("four.O2", body) + 5
    line, col = text.count("\n", 0, at), at - text.rfind("\n", 0, at) - 1
    [loc] = server.definition(uri, line, col)
    assert loc.uri.endswith("/fourbar.mech") and "stdlib" in loc.uri
    with pytest.raises(Exception, match="standard library"):
        server.rename(uri, line, col, "Q2")
    server.close(uri)


def test_completion_in_a_link_list_offers_the_points_in_scope(server, library):
    uri = (library / "machine.mech").as_uri()
    typing = USER.replace("link tie        = [E, S]", "link tie        = [E, ")
    server.open(uri, USER)
    server.wait_for(uri)
    server.change(uri, typing)
    labels = [i.label for i in server.completion(uri, *position(typing, "[E, ", 1, 4))]
    assert {"G1", "G2", "E", "S", "four.O2", "four.B"} <= set(labels)
    assert "rocker_ext" not in labels and "sqrt" not in labels  # points only in a link
    # after `use.`: the part's points; after a number: units; at a statement: the words
    more = USER.replace("    trace E, S", "    trace E, S\n    joint Q = four.")
    server.change(uri, more)
    labels = [i.label for i in server.completion(uri, *position(more, "four.\n", 1, 5))]
    assert {"O2", "O4", "A", "B", "P"} <= set(labels)
    more = USER.replace("    trace E, S", "    trace E, S\n    param q = 12")
    server.change(uri, more)
    labels = [i.label for i in server.completion(uri, *position(more, "= 12", 1, 4))]
    assert "mm" in labels and "deg/s" in labels
    more = USER.replace("    trace E, S", "    trace E, S\n    ")
    server.change(uri, more)
    labels = [i.label for i in server.completion(uri, *position(more, "E, S\n    ", 1, 9))]
    assert "link" in labels and "drive" in labels and "rotary" not in labels
    more = USER.replace("    trace E, S", "    trace E, S\n    drive d rotary ")
    server.change(uri, more)
    labels = [i.label for i in server.completion(uri, *position(more, "rotary ", 1, 7))]
    assert labels == ["at"]
    server.change(uri, USER)
    server.wait_for(uri)


def test_completion_of_std_imports(server, library):
    uri = (library / "new.mech").as_uri()
    text = 'import "std/'
    server.open(uri, text)
    labels = [i.label for i in server.completion(uri, 0, len(text))]
    assert "std/fourbar.mech" in labels and "std/jansen.mech" in labels
    server.close(uri)


def test_rename_a_point_across_the_library(server, library):
    uri = (library / "machine.mech").as_uri()
    lib_uri = (library / "lib.mech").as_uri()
    server.open(uri, USER)
    server.wait_for(uri)
    edit = server.rename(uri, *position(USER, "four.B", 1, 5), "Bk")
    assert set(edit.changes) >= {uri, lib_uri}
    mine = edit.changes[uri]
    assert len(mine) == USER.count("four.B")
    assert all(e.new_text == "Bk" for e in mine)
    with pytest.raises(Exception, match="not a name"):
        server.rename(uri, *position(USER, "four.B", 1, 5), "2x")
    with pytest.raises(Exception, match="already has a name"):
        server.rename(uri, *position(USER, "link tie", 1, 6), "guide")


def test_an_edit_of_an_imported_buffer_reanalyses_its_importers(server, library):
    uri = (library / "machine.mech").as_uri()
    lib_uri = (library / "lib.mech").as_uri()
    lib = (library / "lib.mech").read_text("utf-8")
    server.open(uri, USER)
    server.wait_for(uri)
    server.open(lib_uri, lib)
    server.wait_for(lib_uri)
    seen = server.published[uri]
    broken = lib.replace("mechanism crank_rocker", "mechanism crank_rockr")
    server.change(lib_uri, broken)
    diags = server.wait_for(uri, lambda ds: bool(ds), after=seen)
    assert _codes(diags) == ["M0201"]  # `crank_rocker` is no longer there
    seen = server.published[uri]
    server.change(lib_uri, lib)
    assert server.wait_for(uri, lambda ds: not ds, after=seen) == []
    server.close(lib_uri)


def test_symbols_and_formatting(server, library):
    uri = (library / "machine.mech").as_uri()
    server.open(uri, USER)
    server.wait_for(uri)
    syms = server.symbols(uri)
    names = [s.name for s in syms]
    assert "machine" in names and "lib.mech" in names
    machine = next(s for s in syms if s.name == "machine")
    assert {"four", "E", "S", "rocker_ext", "tie", "guide", "motor"} <= {
        c.name for c in machine.children}
    messy = USER.replace("    link tie        = [E, S]", "  link tie=[E,S]")
    server.change(uri, messy)
    [edit] = server.formatting(uri)
    assert edit.new_text == USER
    server.change(uri, USER + "mechanism (")  # does not parse: no edit
    assert server.formatting(uri) is None
    server.change(uri, USER)
    server.wait_for(uri)


def test_positions_count_utf16_code_units(server, library):
    uri = (library / "emoji.mech").as_uri()
    text = 'import "😀x.mech"\n' + FOURBAR
    server.open(uri, text)
    diags = server.wait_for(uri)
    d = next(d for d in diags if d.code == "M0205")
    assert (d.range.start.line, d.range.start.character) == (0, 7)
    assert d.range.end.character == 7 + len('"😀x.mech"') + 1  # the emoji is 2 units
    server.close(uri)


def test_incremental_changes_are_applied_as_the_editor_sends_them(server, library):
    uri = (library / "incremental.mech").as_uri()
    server.open(uri, FOURBAR)
    assert server.wait_for(uri) == []
    line, col = position(FOURBAR, "[O4, B]", 1, 5)
    server.edit(uri, (line, col), (line, col + 1), "Q")  # `[O4, Q]`
    [d] = server.wait_for(uri)
    assert d.code == "M0201" and d.message.startswith("unknown point `Q`")
    assert (d.range.start.line, d.range.start.character) == (line, col)
    server.edit(uri, (line, col), (line, col + 1), "B")
    assert server.wait_for(uri) == []
    server.close(uri)


def test_utf8_positions_when_the_client_asks_for_them(library):
    caps = types.ClientCapabilities(general=types.GeneralClientCapabilities(
        position_encodings=[types.PositionEncodingKind.Utf8]))
    s = Server(library, capabilities=caps)
    try:
        assert s.init.capabilities.position_encoding == types.PositionEncodingKind.Utf8
        uri = (library / "utf8.mech").as_uri()
        text = 'import "é😀.mech"\n' + FOURBAR
        s.open(uri, text)
        d = next(d for d in s.wait_for(uri) if d.code == "M0205")
        assert d.range.end.character == 7 + len('"é😀.mech"'.encode())
    finally:
        s.stop()


def test_a_file_changed_on_disk_reanalyses_the_open_files_that_import_it(tmp_path):
    (tmp_path / "lib.mech").write_text((REPO / "stdlib" / "fourbar.mech").read_text("utf-8"),
                                       encoding="utf-8")
    s = Server(tmp_path)
    try:
        uri = (tmp_path / "machine.mech").as_uri()
        s.open(uri, USER.replace('"lib.mech"', '"later.mech"'))
        first = s.wait_for(uri)[0]
        assert first.code == "M0205"  # (and then `crank_rocker` is unknown: M0201)
        s.marks[uri] = s.published[uri]
        (tmp_path / "later.mech").write_text((tmp_path / "lib.mech").read_text("utf-8"),
                                             encoding="utf-8")
        s.client.workspace_did_change_watched_files(types.DidChangeWatchedFilesParams(
            changes=[types.FileEvent(uri=(tmp_path / "later.mech").as_uri(),
                                     type=types.FileChangeType.Created)]))
        assert s.wait_for(uri) == []
        s.marks[uri] = s.published[uri]
        (tmp_path / "later.mech").write_text("mechanism other { }\n", encoding="utf-8")
        s.client.workspace_did_change_watched_files(types.DidChangeWatchedFilesParams(
            changes=[types.FileEvent(uri=(tmp_path / "later.mech").as_uri(),
                                     type=types.FileChangeType.Changed)]))
        assert "M0201" in [d.code for d in s.wait_for(uri)]
    finally:
        s.stop()


def test_references_and_rename_reach_files_that_are_not_open(tmp_path):
    lib = (REPO / "stdlib" / "fourbar.mech").read_text("utf-8")
    (tmp_path / "lib.mech").write_text(lib, encoding="utf-8")
    (tmp_path / "one.mech").write_text(USER, encoding="utf-8")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "two.mech").write_text(USER.replace('"lib.mech"', '"../lib.mech"'),
                                               encoding="utf-8")
    (tmp_path / "three.mech").write_text(FOURBAR, encoding="utf-8")  # no `B` of the part
    s = Server(tmp_path)
    try:
        uri = (tmp_path / "lib.mech").as_uri()
        s.open(uri, lib)
        s.wait_for(uri)
        start = lib.index("mechanism crank_rocker")
        at = lib.index("joint  B", start) + 7 if "joint  B" in lib[start:] else \
            lib.index("joint B", start) + 6
        line, col = lib.count("\n", 0, at), at - lib.rfind("\n", 0, at) - 1
        files = {loc.uri.rsplit("/", 1)[-1] for loc in s.references(uri, line, col)}
        assert files == {"lib.mech", "one.mech", "two.mech"}
        edit = s.rename(uri, line, col, "Bk")
        assert len(edit.changes[(tmp_path / "one.mech").as_uri()]) == USER.count("four.B")
        assert (tmp_path / "sub" / "two.mech").as_uri() in edit.changes
    finally:
        s.stop()
