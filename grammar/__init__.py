"""The Lark grammar of the `.mech` language (package data: ``mech.lark``)."""
