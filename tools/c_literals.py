"""c_literals.py -- numpy integers as C source, shared by tools/fixed_vectors_to_c.py and
tools/fixed_pipeline_to_c.py (the const arrays the Cortex-M programs link)."""
import numpy as np

# numpy dtype -> (C element type, fx_vectors.h type tag)
CT = {np.dtype(np.int8): ("int8_t", "FX_I8"), np.dtype(np.int16): ("int16_t", "FX_I16"),
      np.dtype(np.int32): ("int32_t", "FX_I32"), np.dtype(np.int64): ("int64_t", "FX_I64")}


def literal(v, ctype):
    """One value as a C literal of ctype: the minimum of int64 / int32 by its macro (a plain
    -9223372036854775808 is unary minus on an out-of-range constant), int64 through INT64_C."""
    v = int(v)
    if ctype == "int64_t":
        return "INT64_MIN" if v == -(1 << 63) else f"INT64_C({v})"
    if ctype == "int32_t" and v == -(1 << 31):
        return "INT32_MIN"
    return str(v)
