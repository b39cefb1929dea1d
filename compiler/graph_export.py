"""The constraint graph (``lower.ConstraintGraph``) for graph-learning users: as plain edge
lists with kinds (what `mechc sample` stores with a dataset), as a networkx graph
(``Analysis.to_networkx()``), and whether two mechanisms are the same topology up to renaming
(a Weisfeiler–Lehman hash, confirmed by an isomorphism check). networkx is imported inside the
functions that need it, never when the compiler loads.
"""

from __future__ import annotations

from typing import Any

from .lower import ConstraintGraph

__all__ = ["EDGE_KINDS", "VERTEX_KINDS", "edge_lists", "same_topology", "to_networkx",
           "topology_hash"]

#: the vertex kinds, in the order of their integer codes in a dataset (`ground` is a declared
#: point fixed to the frame; the rest are ``lower.VertexKind`` values)
VERTEX_KINDS = ("point", "ground", "ground-ref", "marker", "far-joint", "angle-joint",
                "rolling-joint")
#: the edge kinds, in the order of their integer codes (``lower.EdgeKind`` values)
EDGE_KINDS = ("static", "center", "dynamic", "conceptual")


def _vertex_kind(graph: ConstraintGraph, v: int) -> str:
    kind = graph.vertices[v].kind.value
    return "ground" if kind == "point" and v in graph.ground else kind


def edge_lists(graph: ConstraintGraph) -> dict[str, Any]:
    """The graph as arrays: ``vertex_kind`` (V,) and ``edges`` (E, 2) of vertex indices,
    ``edge_kind`` (E,) (codes into VERTEX_KINDS and EDGE_KINDS), ``vertex_point`` (V,) the
    index of each vertex's point in the mechanism's points (−1 for conceptual vertices), and
    the vertices' names."""
    import numpy as np

    return {
        "vertex_kind": np.array([VERTEX_KINDS.index(_vertex_kind(graph, v.id))
                                 for v in graph.vertices], dtype=np.int8),
        "vertex_point": np.array([-1 if v.point is None else v.point for v in graph.vertices],
                                 dtype=np.int32),
        "edges": np.array([(e.u, e.v) for e in graph.edges], dtype=np.int32).reshape(-1, 2),
        "edge_kind": np.array([EDGE_KINDS.index(e.kind.value) for e in graph.edges],
                              dtype=np.int8),
        "vertex_names": [v.name for v in graph.vertices],
    }


def to_networkx(graph: ConstraintGraph):
    """A ``networkx.MultiGraph``: a node per vertex (its id) with ``name``, ``kind`` (as in
    VERTEX_KINDS), ``point`` (the point's index or None) and the sketch's ``x``, ``y``; an
    edge per constraint with ``kind``, ``owner`` (the declaration) and ``id``."""
    import networkx as nx

    g = nx.MultiGraph(name=graph.model)
    for v in graph.vertices:
        g.add_node(v.id, name=v.name, kind=_vertex_kind(graph, v.id), point=v.point, x=v.x,
                   y=v.y)
    for e in graph.edges:
        g.add_edge(e.u, e.v, key=e.id, kind=e.kind.value, owner=e.owner, id=e.id)
    return g


def _simple(graph: ConstraintGraph):
    """A plain Graph with the kinds only (parallel edges joined into one kind "a+b"): what
    topology hashing and the isomorphism check compare."""
    import networkx as nx

    g = nx.Graph()
    for v in graph.vertices:
        g.add_node(v.id, kind=_vertex_kind(graph, v.id))
    for e in graph.edges:
        if g.has_edge(e.u, e.v):
            kinds = sorted([*g.edges[e.u, e.v]["kind"].split("+"), e.kind.value])
            g.edges[e.u, e.v]["kind"] = "+".join(kinds)
        else:
            g.add_edge(e.u, e.v, kind=e.kind.value)
    return g


def topology_hash(graph: ConstraintGraph) -> str:
    """The Weisfeiler–Lehman hash of the graph with its vertex and edge kinds: equal for two
    mechanisms that are the same topology up to renaming (and, rarely, for two that are not:
    ``same_topology`` confirms)."""
    import networkx as nx

    return str(nx.weisfeiler_lehman_graph_hash(_simple(graph), node_attr="kind",
                                               edge_attr="kind", iterations=4))


def same_topology(a: ConstraintGraph, b: ConstraintGraph) -> bool:
    """Whether the two graphs are isomorphic, vertex and edge kinds kept."""
    import networkx as nx

    ga, gb = _simple(a), _simple(b)
    if (ga.number_of_nodes(), ga.number_of_edges()) != (gb.number_of_nodes(),
                                                        gb.number_of_edges()):
        return False
    match = nx.algorithms.isomorphism.categorical_node_match("kind", None)
    ematch = nx.algorithms.isomorphism.categorical_edge_match("kind", None)
    return bool(nx.is_isomorphic(ga, gb, node_match=match, edge_match=ematch))
