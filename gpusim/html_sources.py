"""The source text of a technique's shaders, by name, for the run page to show beside listings.

The frame record holds each shader's scheduled listing under the draw's name, not the shader
function. A technique's shaders are functions of its module and of the ``*_shaders`` modules it
imports (a shader takes the shader context ``sh`` first); a listing whose name is one of them
gets its source, any other shows none (the page says so).
"""
from __future__ import annotations

import inspect
from types import ModuleType


def _shader_modules(tech: ModuleType) -> list[ModuleType]:
    mods = [tech]
    for value in vars(tech).values():
        if inspect.ismodule(value) and value.__name__.rsplit(".", 1)[-1].endswith("shaders"):
            mods.append(value)
    return mods


def _is_shader(fn) -> bool:
    try:
        params = list(inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        return False
    return bool(params) and params[0] == "sh"


def shader_sources(tech: ModuleType, names) -> dict[str, str]:
    """Shader name -> source, for each of ``names`` that is a shader function of ``tech``'s
    module or its shader modules (or a shader function ``tech``'s module imported by name)."""
    found: dict[str, str] = {}
    wanted = set(names)
    for mod in _shader_modules(tech):
        for name in wanted - set(found):
            fn = getattr(mod, name, None)
            if inspect.isfunction(fn) and _is_shader(fn):
                try:
                    found[name] = inspect.getsource(fn)
                except (OSError, TypeError):
                    continue
    return found
