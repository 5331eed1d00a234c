"""Calls between compiled functions through their addresses (a numba intrinsic).

numba links the code of every compiled callee into its caller and optimises and emits the
whole again, so a call chain n deep compiles its innermost function n times. :func:`call`
calls a dispatcher's compiled function through its address instead: the caller holds a
declaration-free indirect call, and each function is optimised and emitted once. The address
is looked up (compiling or loading the callee from numba's cache) at the call's first run, by
the callee's module and name and the argument types the caller was typed with, and kept in
the caller's module. :func:`call_as` declares the return type instead of compiling the callee
while the caller is typed, so that a callee a run never reaches is never compiled.
"""

from __future__ import annotations

import hashlib
import importlib
from typing import Any

from llvmlite import ir
from numba.core import cgutils, types
from numba.core.typing import signature
from numba.extending import intrinsic


def _address(key: tuple[str, str, tuple[Any, ...], Any]) -> int:
    """The compiled entry point (numba's calling convention) of ``module.qualname`` for
    ``argtypes``, checked to return ``restype``."""
    module, qualname, argtypes, restype = key
    disp: Any = importlib.import_module(module)
    for part in qualname.split("."):
        disp = getattr(disp, part)
    if argtypes not in disp.overloads:
        disp.compile(argtypes)  # loaded from numba's cache, or compiled
    cres = disp.overloads[argtypes]
    if cres.signature.return_type != restype:
        raise TypeError(f"{qualname}{argtypes} returns {cres.signature.return_type}, declared {restype}")
    return int(cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name))


def _typer(fn: Any, args: Any, like: Any) -> Any:
    """The intrinsic of ``fn(*args)`` through its address; its return type: ``like``'s, else
    the callee's, compiled now."""
    if not isinstance(fn, types.Dispatcher) or not isinstance(args, types.BaseTuple):
        return None
    disp = fn.dispatcher
    given: tuple[Any, ...] = tuple(args.types)  # type: ignore[attr-defined]
    argtypes = tuple(types.unliteral(t) for t in given)
    if like is None:
        disp.compile(argtypes)
        restype = disp.overloads[argtypes].signature.return_type
    else:
        restype = types.unliteral(like)
    key = (disp.py_func.__module__, disp.py_func.__qualname__, argtypes, restype)
    name = "vairdata.addr." + disp.py_func.__qualname__ + "." + hashlib.sha1(repr(key).encode()).hexdigest()

    def codegen(context: Any, builder: Any, sig: Any, llargs: Any) -> Any:
        vals = [context.cast(builder, builder.extract_value(llargs[1], i), t, a)
                for i, (t, a) in enumerate(zip(given, argtypes, strict=True))]  # fmt: skip
        voidptr = cgutils.voidptr_t
        mod = builder.module
        slot = mod.globals.get(name)
        if slot is None:
            slot = cgutils.add_global_variable(mod, voidptr, name)
            slot.linkage = "internal"
            slot.initializer = ir.Constant(voidptr, None)
        with builder.if_then(cgutils.is_null(builder, builder.load(slot)), likely=False):
            pyapi = context.get_python_api(builder)
            gil = pyapi.gil_ensure()
            func = pyapi.unserialize(pyapi.serialize_object(_address))
            arg = pyapi.unserialize(pyapi.serialize_object(key))
            res = pyapi.call_function_objargs(func, [arg])
            pyapi.decref(func)
            pyapi.decref(arg)
            with builder.if_then(cgutils.is_null(builder, res), likely=False):
                pyapi.gil_release(gil)
                context.call_conv.return_exc(builder)
            builder.store(pyapi.long_as_voidptr(res), slot)
            pyapi.decref(res)
            pyapi.gil_release(gil)
        fnty = context.call_conv.get_function_type(restype, argtypes)
        fnptr = builder.bitcast(builder.load(slot), fnty.as_pointer())
        status, out = context.call_conv.call_function(builder, fnptr, restype, argtypes, vals)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return out

    return codegen, restype


def _call(typingctx: Any, fn: Any, args: Any) -> Any:
    """``call(fn, (a, b, ...))``: ``fn(a, b, ...)`` through the address of its compiled code
    (compiled, or loaded from the cache, while the caller is typed)."""
    found = _typer(fn, args, None)
    return None if found is None else (signature(found[1], fn, args), found[0])


def _call_as(typingctx: Any, fn: Any, args: Any, like: Any) -> Any:
    """``call_as(fn, (a, b, ...), like)``: as :func:`call`, declared to return the type of ``like``
    (a value, e.g. ``0.0``): ``fn`` is compiled at the call's first run, if ever."""
    found = _typer(fn, args, like)
    return None if found is None else (signature(found[1], fn, args, like), found[0])


call: Any = intrinsic(_call)
call_as: Any = intrinsic(_call_as)
