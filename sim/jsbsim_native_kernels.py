"""JSBSim's functions called from compiled code (sim.jsbsim_native says how and why): the calls
by address, and `run_steps`, the truth's stepping loop. Python reaches run_steps through
sim.precompiled (ahead-of-time code, no numba to load); compiled callers (sim.compiled_periods)
import it from here.
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from sim import wind as wind_profile
from sim.jsbsim_native import H_FDM, H_GET, H_HEIGHT, H_RUN, H_SET, H_WIND_EAST, H_WIND_NORTH

_BYTE_PTR = ir.IntType(8).as_pointer()
_wind_speed = njit(cache=True)(wind_profile.wind_profile_speed_mps)  # sim.wind's rule, compiled


@intrinsic
def _call_bool(typingctx, function, instance):
    """bool function(instance*): a C++ member function returning bool, at a runtime address."""

    def codegen(context, builder, signature, args):
        fn_type = ir.FunctionType(ir.IntType(8), [_BYTE_PTR])
        fn = builder.inttoptr(args[0], fn_type.as_pointer())
        result = builder.call(fn, [builder.inttoptr(args[1], _BYTE_PTR)])
        return builder.icmp_unsigned(
            "!=", builder.and_(result, ir.Constant(ir.IntType(8), 1)), ir.Constant(ir.IntType(8), 0)
        )

    return types.boolean(types.uint64, types.uint64), codegen


@intrinsic
def _call_double(typingctx, function, instance):
    """double function(instance*)."""

    def codegen(context, builder, signature, args):
        fn_type = ir.FunctionType(ir.DoubleType(), [_BYTE_PTR])
        fn = builder.inttoptr(args[0], fn_type.as_pointer())
        return builder.call(fn, [builder.inttoptr(args[1], _BYTE_PTR)])

    return types.float64(types.uint64, types.uint64), codegen


@intrinsic
def _call_set_double(typingctx, function, instance, value):
    """bool function(instance*, double), its result ignored (SGPropertyNode::setDoubleValue)."""

    def codegen(context, builder, signature, args):
        fn_type = ir.FunctionType(ir.IntType(8), [_BYTE_PTR, ir.DoubleType()])
        fn = builder.inttoptr(args[0], fn_type.as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], _BYTE_PTR), args[2]])
        return context.get_dummy_value()

    return types.none(types.uint64, types.uint64, types.float64), codegen


@njit(cache=True)
def run_steps(handles, nodes, raw, first_row, steps, wind_varies, wind):
    """`steps` JSBSim steps, each row of `nodes` read into raw[first_row + k] after its run().
    With wind_varies, before each run() the wind at the CG's height is written as
    JsbsimRocket._write_wind_here does: h = h_sl - h0 + pad_cg, V = V_ref (max(h, floor) /
    h_ref)^alpha (sim.wind.wind_profile_speed_mps), north/east = V cos/sin(towards) /
    m_per_ft. Returns the steps taken (fewer when Run() returned false: JSBSim stopped)."""
    run, get, set_value, fdm = handles[H_RUN], handles[H_GET], handles[H_SET], handles[H_FDM]
    n_nodes = nodes.shape[0]
    w = wind[0]  # the WIND_CONSTANTS record
    for k in range(steps):
        if wind_varies:
            h = _call_double(get, handles[H_HEIGHT]) - w.h0 + w.pad_cg
            speed = _wind_speed(h, w.speed, w.ref_height, w.exponent, w.floor)
            _call_set_double(set_value, handles[H_WIND_NORTH], speed * w.north / w.m_per_ft)
            _call_set_double(set_value, handles[H_WIND_EAST], speed * w.east / w.m_per_ft)
        if not _call_bool(run, fdm):
            return k
        row = raw[first_row + k]
        for j in range(n_nodes):
            row[j] = _call_double(get, nodes[j])
    return steps
