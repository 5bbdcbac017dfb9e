"""MuJoCo's step and the impedance law in one compiled loop: a control period's physics
steps in one call across the binding instead of five per step.

The loop calls MuJoCo's C API (``mj_step1``, ``mj_fullM``, ``mj_jacSite``, ``mj_step2``)
through function pointers taken from the bundled ``libmujoco`` and passed in as integers,
so the compiled code holds no addresses and numba can cache it on disk. It runs the same
functions in the same order as the adapter's per-step path, so the states are the same to
the bit (envs/tests/test_env.py). It returns after the first step that ends in contact:
the env reads the contact's penetration and wrench there, as on the per-step path.
"""

import ctypes
import os

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .impedance import impedance_torque


def _pointer(builder, value):
    return builder.inttoptr(value, ir.IntType(8).as_pointer())


@intrinsic
def _call_model_data(typingctx, fn, m, d):
    """``fn(m, d)``: mj_step1 and mj_step2."""

    def codegen(context, builder, signature, args):
        fn_type = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()] * 2)
        target = builder.inttoptr(args[0], fn_type.as_pointer())
        builder.call(target, [_pointer(builder, args[1]), _pointer(builder, args[2])])
        return context.get_dummy_value()

    return types.none(types.intp, types.intp, types.intp), codegen


@intrinsic
def _call_model_data_out(typingctx, fn, m, d, out):
    """``fn(m, d, out)``: mj_fullM."""

    def codegen(context, builder, signature, args):
        fn_type = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()] * 3)
        target = builder.inttoptr(args[0], fn_type.as_pointer())
        builder.call(target, [_pointer(builder, a) for a in args[1:]])
        return context.get_dummy_value()

    return types.none(types.intp, types.intp, types.intp, types.intp), codegen


@intrinsic
def _call_jacobian(typingctx, fn, m, d, jacp, jacr, site):
    """``fn(m, d, jacp, jacr, site)``: mj_jacSite."""

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        fn_type = ir.FunctionType(ir.VoidType(), [i8p, i8p, i8p, i8p, ir.IntType(32)])
        target = builder.inttoptr(args[0], fn_type.as_pointer())
        site = builder.trunc(args[5], ir.IntType(32))
        builder.call(target, [_pointer(builder, a) for a in args[1:5]] + [site])
        return context.get_dummy_value()

    return types.none(types.intp, types.intp, types.intp, types.intp, types.intp, types.intp), codegen


def mujoco_functions():
    """Addresses of mj_step1, mj_fullM, mj_jacSite and mj_step2 in the libmujoco the
    bindings load, as an int64 array."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    names = [n for n in os.listdir(folder) if n.startswith("libmujoco.so")]
    if not names:
        raise OSError(f"no libmujoco.so beside the mujoco package in {folder}")
    lib = ctypes.CDLL(os.path.join(folder, sorted(names)[0]))
    return np.array(
        [ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in ("mj_step1", "mj_fullM", "mj_jacSite", "mj_step2")],
        dtype=np.int64,
    )


@njit(cache=True)
def steps_until_contact(functions, model, data, site, ncon, qfrc_applied, q, qd, mass, bias, p, r, jac,
                        command, posture, work, steps, prepared):
    """Up to ``steps`` physics steps under the impedance law; the number taken, which
    ends early at the first step after which ``ncon[0]`` (MuJoCo's contact count) is
    not zero. ``prepared``: the first step's ``mj_step1`` has already run."""
    jacp = jac.ctypes.data
    jacr = jacp + 3 * jac.shape[1] * 8
    for i in range(steps):
        if i > 0 or not prepared:
            _call_model_data(functions[0], model, data)
        _call_model_data_out(functions[1], model, data, mass.ctypes.data)
        _call_jacobian(functions[2], model, data, jacp, jacr, site)
        qfrc_applied[:] = impedance_torque(q, qd, mass, bias, p, r, jac, command, posture, work)
        _call_model_data(functions[3], model, data)
        if ncon[0] > 0:
            return i + 1
    return steps


@njit(cache=True)
def any_nonzero(counts):
    """Whether any of MuJoCo's warning counters is set."""
    for c in counts:
        if c != 0:
            return True
    return False


@njit(cache=True)
def smallest(values, n):
    """The smallest of ``values[:n]`` (n >= 1): MuJoCo's deepest contact distance."""
    low = values[0]
    for i in range(1, n):
        if values[i] < low:
            low = values[i]
    return low
