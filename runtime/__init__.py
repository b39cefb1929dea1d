"""The mechc runtime: executes solving plans with numpy (arrives with the plan/runtime issue).

The runtime imports only the compiler's plain data types (never the AST or Lark).
"""
