"""The exception hierarchy: one class per vfslam_error code, each carrying the library's code and
its message (vfslam_last_error(): which node, which field, file:line).

    Error                       every failure of the library (also has .code, .message, .index)
    +- InputError               the input was refused; a ValueError and a TypeError too
    |  +- InvalidArgument       -1  wrong shape or dtype, unknown keyword, config value out of range
    |  +- NotFinite             -2  NaN or infinity in a number
    |  +- NotPositiveDefinite   -3  an information matrix that is not SPD
    |  +- SelfLoop              -4  an edge from a node to itself
    |  +- UnknownNode           -5  an id never added as a keyframe
    |  +- DuplicateNode         -6  a keyframe id added twice
    |  +- BadLimits             -9  limits of zero or too large
    |  +- BadGps               -18  latitude/longitude out of range, std_m <= 0
    |  +- ParseError           -16  a malformed file (the message says file:line: reason)
    +- CapacityError            -7  the arena is full (raise the max_* keywords); -8 too small
    +- SolveError               the solve could not produce a map; a RuntimeError too
    |  +- Disconnected         -10  more than one connected component
    |  +- RankDeficient        -11
    |  +- NumericalError       -12
    |  +- NoSolution           -14  a pose asked for before one exists
    |  +- EmptyGraph           -15
    |  +- GpsDegenerate        -19
    +- OutOfMemory             -13  also a MemoryError
    +- IOError_                -17  a file could not be read or written; also an OSError
    +- NotAvailable            -20  a feature not built in (GeographicLib); also NotImplementedError
"""


class Error(Exception):
    """A vfslam failure: ``code`` (the negative vfslam_error), ``message`` (vfslam_last_error()),
    ``index`` (for bulk calls: the row of the array that was refused, else None)."""

    def __init__(self, code, message, index=None):
        super().__init__(message)
        self.code = code
        self.message = message
        self.index = index

    def __str__(self):
        return self.message if self.index is None else "%s (row %d)" % (self.message, self.index)


class InputError(Error, ValueError, TypeError):
    """The input was refused; nothing was changed by the call that raised it."""


class SolveError(Error, RuntimeError):
    """The solve failed; the previous poses stay readable."""


def _make(name, base, doc):
    return type(name, (base,), {"__doc__": doc})


InvalidArgument = _make("InvalidArgument", InputError, "VFSLAM_ERR_INVALID_ARGUMENT (-1)")
NotFinite = _make("NotFinite", InputError, "VFSLAM_ERR_NOT_FINITE (-2)")
NotPositiveDefinite = _make("NotPositiveDefinite", InputError, "VFSLAM_ERR_NOT_POSITIVE_DEFINITE (-3)")
SelfLoop = _make("SelfLoop", InputError, "VFSLAM_ERR_SELF_LOOP (-4)")
UnknownNode = _make("UnknownNode", InputError, "VFSLAM_ERR_UNKNOWN_NODE (-5)")
DuplicateNode = _make("DuplicateNode", InputError, "VFSLAM_ERR_DUPLICATE_NODE (-6)")
CapacityError = _make("CapacityError", Error, "VFSLAM_ERR_CAPACITY (-7) and BUFFER_TOO_SMALL (-8)")
BadLimits = _make("BadLimits", InputError, "VFSLAM_ERR_BAD_LIMITS (-9)")
Disconnected = _make("Disconnected", SolveError, "VFSLAM_ERR_DISCONNECTED (-10)")
RankDeficient = _make("RankDeficient", SolveError, "VFSLAM_ERR_RANK_DEFICIENT (-11)")
NumericalError = _make("NumericalError", SolveError, "VFSLAM_ERR_NUMERICAL (-12)")
OutOfMemory = type("OutOfMemory", (Error, MemoryError), {"__doc__": "VFSLAM_ERR_OUT_OF_MEMORY (-13)"})
NoSolution = _make("NoSolution", SolveError, "VFSLAM_ERR_NO_SOLUTION (-14)")
EmptyGraph = _make("EmptyGraph", SolveError, "VFSLAM_ERR_EMPTY (-15)")
ParseError = _make("ParseError", InputError, "VFSLAM_ERR_PARSE (-16)")
IOError_ = type("IOError_", (Error, OSError), {"__doc__": "VFSLAM_ERR_IO (-17)"})
BadGps = _make("BadGps", InputError, "VFSLAM_ERR_BAD_GPS (-18)")
GpsDegenerate = _make("GpsDegenerate", SolveError, "VFSLAM_ERR_GPS_DEGENERATE (-19)")
NotAvailable = type("NotAvailable", (Error, NotImplementedError),
                    {"__doc__": "VFSLAM_ERR_NOT_AVAILABLE (-20)"})
BadAlignment = _make("BadAlignment", Error, "VFSLAM_ERR_BAD_ALIGNMENT (-21): never raised by Graph")
ScratchExhausted = _make("ScratchExhausted", SolveError, "VFSLAM_ERR_SCRATCH (-22)")
SolveMemoryLimit = type("SolveMemoryLimit", (SolveError, MemoryError),
                        {"__doc__": "VFSLAM_ERR_SOLVE_MEMORY_LIMIT (-23)"})
LiveHandle = _make("LiveHandle", Error, "VFSLAM_ERR_LIVE_HANDLE (-24): never raised by Graph")

BY_CODE = {
    -1: InvalidArgument, -2: NotFinite, -3: NotPositiveDefinite, -4: SelfLoop, -5: UnknownNode,
    -6: DuplicateNode, -7: CapacityError, -8: CapacityError, -9: BadLimits, -10: Disconnected,
    -11: RankDeficient, -12: NumericalError, -13: OutOfMemory, -14: NoSolution, -15: EmptyGraph,
    -16: ParseError, -17: IOError_, -18: BadGps, -19: GpsDegenerate, -20: NotAvailable,
    -21: BadAlignment, -22: ScratchExhausted, -23: SolveMemoryLimit, -24: LiveHandle,
}

__all__ = ["Error", "InputError", "SolveError", "BY_CODE"] + sorted(
    {c.__name__ for c in BY_CODE.values()})
