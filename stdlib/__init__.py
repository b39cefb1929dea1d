"""The bundled standard library of `.mech` parts, importable as ``import "std/..."``."""
