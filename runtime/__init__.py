"""The mechc runtime: executing solving plans with numpy (``execute.py``), results and their file
(``result.py``), writing files atomically (``files.py``), and drawing results (``draw/``).

The runtime imports only the compiler's plain data (``compiler/steps.py``, ``compiler/law.py``),
never the AST, the resolver or Lark.
"""
