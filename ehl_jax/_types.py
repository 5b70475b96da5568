"""Array type aliases shared by the package (jaxtyping)."""

from jaxtyping import Array, Float

Scalar = Float[Array, ""]
Cells = Float[Array, " cells"]
Faces = Float[Array, " faces"]
CellMatrix = Float[Array, "cells cells"]
State = Float[Array, " state"]

__all__ = ["Array", "Float", "Scalar", "Cells", "Faces", "CellMatrix", "State"]
