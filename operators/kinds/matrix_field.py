# SPDX-License-Identifier: GPL-3.0-or-later
"""Matrix Field (techniques §4): any point-dependent matrix, p' = M(p) p, with nine safe
expressions in x, y, z, t (seconds), a, b, c."""

from bpy.props import FloatProperty, StringProperty

from ...morph_addon import expr, global_deform
from .base import DeformerError, Kind, core, reevaluate

MATRIX_ENTRIES = tuple(f"m{r}{c}" for r in range(3) for c in range(3))
MATRIX_VARIABLES = ("x", "y", "z", "t", "a", "b", "c")


def _matrix_entry(row, col):
    return StringProperty(
        name=f"M{row}{col}", default="1" if row == col else "0", update=reevaluate,
        description=(f"Row {row + 1}, column {col + 1} of M(p): an expression in x, y, z, "
                     "t (seconds), a, b, c"),
    )


def _parameter(name):
    return FloatProperty(name=name, default=0.0, update=reevaluate,
                         description=f"Keyframable parameter '{name}' used in the matrix "
                                     "expressions")


class MatrixField(Kind):
    id = 'MATRIX_FIELD'
    number = 3
    label = "Matrix Field"
    icon = 'MOD_LATTICE'
    description = "p' = M(p) p with nine expressions in x, y, z, t, a, b, c (techniques §4)"
    params = MATRIX_ENTRIES + ('param_a', 'param_b', 'param_c')
    finite_output = True
    properties = {**{f"m{r}{c}": _matrix_entry(r, c) for r in range(3) for c in range(3)},
                  "param_a": _parameter("a"), "param_b": _parameter("b"),
                  "param_c": _parameter("c")}

    #: texts -> compiled matrix or the refusal's message; a refused text costs nothing
    #: per frame (it is not parsed again)
    _compiled = {}

    @classmethod
    def compiled(cls, d):
        texts = tuple(getattr(d, e) for e in MATRIX_ENTRIES)
        entry = cls._compiled.get(texts)
        if entry is None:
            too_long = [(e, len(t)) for e, t in zip(MATRIX_ENTRIES, texts)
                        if len(t) > expr.MAX_SOURCE_LENGTH]
            if too_long:
                e, length = too_long[0]
                entry = DeformerError(f"matrix entry {e} is too long ({length:,} characters; "
                                      f"at most {expr.MAX_SOURCE_LENGTH:,})")
            else:
                try:
                    entry = core(expr.compile_matrix, texts, variables=MATRIX_VARIABLES)
                except DeformerError as exc:
                    entry = exc
            if len(cls._compiled) >= 256:
                cls._compiled.clear()
            cls._compiled[texts] = entry
        if isinstance(entry, DeformerError):
            raise DeformerError(str(entry))
        return entry

    def signature(self, d, ctx):
        sig = super().signature(d, ctx)
        try:
            uses_time = self.compiled(d).uses_time
        except DeformerError:
            uses_time = False
        return sig + ((ctx.time,) if uses_time else ())

    def deform(self, d, co, ctx):
        matrix = self.compiled(d)

        def fn(points):
            return matrix(points, t=ctx.time, a=d.param_a, b=d.param_b, c=d.param_c)

        return core(global_deform.matrix_field, co, fn)

    def draw(self, layout, obj, d):
        layout.prop(d, "frame_object")
        layout.label(text="p' = M(p) p, entries in x, y, z, t (seconds), a, b, c")
        grid = layout.grid_flow(row_major=True, columns=3, even_columns=True, align=True)
        for entry in MATRIX_ENTRIES:
            grid.prop(d, entry, text="")
        col = layout.column(align=True)
        col.prop(d, "param_a")
        col.prop(d, "param_b")
        col.prop(d, "param_c")


KIND = MatrixField()
