from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Method(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    METHOD_UNSPECIFIED: _ClassVar[Method]
    METHOD_QP: _ClassVar[Method]
    METHOD_CLOSED_FORM: _ClassVar[Method]
    METHOD_CLOSED_FORM_PARTICULAR: _ClassVar[Method]
    METHOD_MOORE_PENROSE: _ClassVar[Method]
    METHOD_MOORE_PENROSE_PARTICULAR: _ClassVar[Method]

class Solver(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SOLVER_UNSPECIFIED: _ClassVar[Solver]
    SOLVER_OSQP: _ClassVar[Solver]
    SOLVER_PROXSUITE: _ClassVar[Solver]
    SOLVER_DAQP: _ClassVar[Solver]

class Status(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    STATUS_UNSPECIFIED: _ClassVar[Status]
    STATUS_OK: _ClassVar[Status]
    STATUS_SCALED: _ClassVar[Status]
    STATUS_INFEASIBLE: _ClassVar[Status]
    STATUS_SINGULAR: _ClassVar[Status]
    STATUS_SOLVER_FAILED: _ClassVar[Status]
    STATUS_INVALID_REQUEST: _ClassVar[Status]
METHOD_UNSPECIFIED: Method
METHOD_QP: Method
METHOD_CLOSED_FORM: Method
METHOD_CLOSED_FORM_PARTICULAR: Method
METHOD_MOORE_PENROSE: Method
METHOD_MOORE_PENROSE_PARTICULAR: Method
SOLVER_UNSPECIFIED: Solver
SOLVER_OSQP: Solver
SOLVER_PROXSUITE: Solver
SOLVER_DAQP: Solver
STATUS_UNSPECIFIED: Status
STATUS_OK: Status
STATUS_SCALED: Status
STATUS_INFEASIBLE: Status
STATUS_SINGULAR: Status
STATUS_SOLVER_FAILED: Status
STATUS_INVALID_REQUEST: Status

class Matrix(_message.Message):
    __slots__ = ("rows", "cols", "data")
    ROWS_FIELD_NUMBER: _ClassVar[int]
    COLS_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    rows: int
    cols: int
    data: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, rows: _Optional[int] = ..., cols: _Optional[int] = ..., data: _Optional[_Iterable[float]] = ...) -> None: ...

class Term(_message.Message):
    __slots__ = ("point", "jacobian", "velocity", "weight")
    POINT_FIELD_NUMBER: _ClassVar[int]
    JACOBIAN_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_FIELD_NUMBER: _ClassVar[int]
    point: str
    jacobian: Matrix
    velocity: _containers.RepeatedScalarFieldContainer[float]
    weight: float
    def __init__(self, point: _Optional[str] = ..., jacobian: _Optional[_Union[Matrix, _Mapping]] = ..., velocity: _Optional[_Iterable[float]] = ..., weight: _Optional[float] = ...) -> None: ...

class SolveRequest(_message.Message):
    __slots__ = ("robot", "q", "terms", "ee_jacobian", "ee_velocity", "qdot_min", "qdot_max", "method", "solver", "strict", "cross_check", "ee_weight", "client_id", "seq", "constraints", "obstacles", "inequality_matrix", "inequality_bound", "inequality_labels", "references", "world", "posture")
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    Q_FIELD_NUMBER: _ClassVar[int]
    TERMS_FIELD_NUMBER: _ClassVar[int]
    EE_JACOBIAN_FIELD_NUMBER: _ClassVar[int]
    EE_VELOCITY_FIELD_NUMBER: _ClassVar[int]
    QDOT_MIN_FIELD_NUMBER: _ClassVar[int]
    QDOT_MAX_FIELD_NUMBER: _ClassVar[int]
    METHOD_FIELD_NUMBER: _ClassVar[int]
    SOLVER_FIELD_NUMBER: _ClassVar[int]
    STRICT_FIELD_NUMBER: _ClassVar[int]
    CROSS_CHECK_FIELD_NUMBER: _ClassVar[int]
    EE_WEIGHT_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    CONSTRAINTS_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    INEQUALITY_MATRIX_FIELD_NUMBER: _ClassVar[int]
    INEQUALITY_BOUND_FIELD_NUMBER: _ClassVar[int]
    INEQUALITY_LABELS_FIELD_NUMBER: _ClassVar[int]
    REFERENCES_FIELD_NUMBER: _ClassVar[int]
    WORLD_FIELD_NUMBER: _ClassVar[int]
    POSTURE_FIELD_NUMBER: _ClassVar[int]
    robot: str
    q: _containers.RepeatedScalarFieldContainer[float]
    terms: _containers.RepeatedCompositeFieldContainer[Term]
    ee_jacobian: Matrix
    ee_velocity: _containers.RepeatedScalarFieldContainer[float]
    qdot_min: _containers.RepeatedScalarFieldContainer[float]
    qdot_max: _containers.RepeatedScalarFieldContainer[float]
    method: Method
    solver: Solver
    strict: bool
    cross_check: bool
    ee_weight: float
    client_id: str
    seq: int
    constraints: Constraints
    obstacles: _containers.RepeatedCompositeFieldContainer[Obstacle]
    inequality_matrix: Matrix
    inequality_bound: _containers.RepeatedScalarFieldContainer[float]
    inequality_labels: _containers.RepeatedScalarFieldContainer[str]
    references: ReferenceRequest
    world: str
    posture: Posture
    def __init__(self, robot: _Optional[str] = ..., q: _Optional[_Iterable[float]] = ..., terms: _Optional[_Iterable[_Union[Term, _Mapping]]] = ..., ee_jacobian: _Optional[_Union[Matrix, _Mapping]] = ..., ee_velocity: _Optional[_Iterable[float]] = ..., qdot_min: _Optional[_Iterable[float]] = ..., qdot_max: _Optional[_Iterable[float]] = ..., method: _Optional[_Union[Method, str]] = ..., solver: _Optional[_Union[Solver, str]] = ..., strict: _Optional[bool] = ..., cross_check: _Optional[bool] = ..., ee_weight: _Optional[float] = ..., client_id: _Optional[str] = ..., seq: _Optional[int] = ..., constraints: _Optional[_Union[Constraints, _Mapping]] = ..., obstacles: _Optional[_Iterable[_Union[Obstacle, _Mapping]]] = ..., inequality_matrix: _Optional[_Union[Matrix, _Mapping]] = ..., inequality_bound: _Optional[_Iterable[float]] = ..., inequality_labels: _Optional[_Iterable[str]] = ..., references: _Optional[_Union[ReferenceRequest, _Mapping]] = ..., world: _Optional[str] = ..., posture: _Optional[_Union[Posture, _Mapping]] = ...) -> None: ...

class Posture(_message.Message):
    __slots__ = ("q_nominal", "weight", "gain")
    Q_NOMINAL_FIELD_NUMBER: _ClassVar[int]
    WEIGHT_FIELD_NUMBER: _ClassVar[int]
    GAIN_FIELD_NUMBER: _ClassVar[int]
    q_nominal: _containers.RepeatedScalarFieldContainer[float]
    weight: float
    gain: float
    def __init__(self, q_nominal: _Optional[_Iterable[float]] = ..., weight: _Optional[float] = ..., gain: _Optional[float] = ...) -> None: ...

class SolveResponse(_message.Message):
    __slots__ = ("qdot", "status", "message", "task_scale", "ee_residual", "cost", "solve_time_us", "cross_check_max_diff", "active_bounds", "seq", "active_constraints", "acceleration_relaxation", "world", "world_stamp", "world_seq", "world_age", "references", "server_id")
    QDOT_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    TASK_SCALE_FIELD_NUMBER: _ClassVar[int]
    EE_RESIDUAL_FIELD_NUMBER: _ClassVar[int]
    COST_FIELD_NUMBER: _ClassVar[int]
    SOLVE_TIME_US_FIELD_NUMBER: _ClassVar[int]
    CROSS_CHECK_MAX_DIFF_FIELD_NUMBER: _ClassVar[int]
    ACTIVE_BOUNDS_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    ACTIVE_CONSTRAINTS_FIELD_NUMBER: _ClassVar[int]
    ACCELERATION_RELAXATION_FIELD_NUMBER: _ClassVar[int]
    WORLD_FIELD_NUMBER: _ClassVar[int]
    WORLD_STAMP_FIELD_NUMBER: _ClassVar[int]
    WORLD_SEQ_FIELD_NUMBER: _ClassVar[int]
    WORLD_AGE_FIELD_NUMBER: _ClassVar[int]
    REFERENCES_FIELD_NUMBER: _ClassVar[int]
    SERVER_ID_FIELD_NUMBER: _ClassVar[int]
    qdot: _containers.RepeatedScalarFieldContainer[float]
    status: Status
    message: str
    task_scale: float
    ee_residual: float
    cost: float
    solve_time_us: float
    cross_check_max_diff: float
    active_bounds: _containers.RepeatedScalarFieldContainer[int]
    seq: int
    active_constraints: _containers.RepeatedScalarFieldContainer[str]
    acceleration_relaxation: float
    world: str
    world_stamp: float
    world_seq: int
    world_age: float
    references: _containers.RepeatedCompositeFieldContainer[Term]
    server_id: str
    def __init__(self, qdot: _Optional[_Iterable[float]] = ..., status: _Optional[_Union[Status, str]] = ..., message: _Optional[str] = ..., task_scale: _Optional[float] = ..., ee_residual: _Optional[float] = ..., cost: _Optional[float] = ..., solve_time_us: _Optional[float] = ..., cross_check_max_diff: _Optional[float] = ..., active_bounds: _Optional[_Iterable[int]] = ..., seq: _Optional[int] = ..., active_constraints: _Optional[_Iterable[str]] = ..., acceleration_relaxation: _Optional[float] = ..., world: _Optional[str] = ..., world_stamp: _Optional[float] = ..., world_seq: _Optional[int] = ..., world_age: _Optional[float] = ..., references: _Optional[_Iterable[_Union[Term, _Mapping]]] = ..., server_id: _Optional[str] = ...) -> None: ...

class Sphere(_message.Message):
    __slots__ = ("center", "radius")
    CENTER_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    center: _containers.RepeatedScalarFieldContainer[float]
    radius: float
    def __init__(self, center: _Optional[_Iterable[float]] = ..., radius: _Optional[float] = ...) -> None: ...

class Circle(_message.Message):
    __slots__ = ("center", "radius")
    CENTER_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    center: _containers.RepeatedScalarFieldContainer[float]
    radius: float
    def __init__(self, center: _Optional[_Iterable[float]] = ..., radius: _Optional[float] = ...) -> None: ...

class Capsule(_message.Message):
    __slots__ = ("a", "b", "radius")
    A_FIELD_NUMBER: _ClassVar[int]
    B_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    a: _containers.RepeatedScalarFieldContainer[float]
    b: _containers.RepeatedScalarFieldContainer[float]
    radius: float
    def __init__(self, a: _Optional[_Iterable[float]] = ..., b: _Optional[_Iterable[float]] = ..., radius: _Optional[float] = ...) -> None: ...

class Obstacle(_message.Message):
    __slots__ = ("id", "sphere", "capsule", "circle", "point_cloud", "flexible", "max_impact_speed", "label")
    ID_FIELD_NUMBER: _ClassVar[int]
    SPHERE_FIELD_NUMBER: _ClassVar[int]
    CAPSULE_FIELD_NUMBER: _ClassVar[int]
    CIRCLE_FIELD_NUMBER: _ClassVar[int]
    POINT_CLOUD_FIELD_NUMBER: _ClassVar[int]
    FLEXIBLE_FIELD_NUMBER: _ClassVar[int]
    MAX_IMPACT_SPEED_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    id: str
    sphere: Sphere
    capsule: Capsule
    circle: Circle
    point_cloud: PointCloud
    flexible: bool
    max_impact_speed: float
    label: str
    def __init__(self, id: _Optional[str] = ..., sphere: _Optional[_Union[Sphere, _Mapping]] = ..., capsule: _Optional[_Union[Capsule, _Mapping]] = ..., circle: _Optional[_Union[Circle, _Mapping]] = ..., point_cloud: _Optional[_Union[PointCloud, _Mapping]] = ..., flexible: _Optional[bool] = ..., max_impact_speed: _Optional[float] = ..., label: _Optional[str] = ...) -> None: ...

class PointCloud(_message.Message):
    __slots__ = ("points", "radius", "dim")
    POINTS_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    DIM_FIELD_NUMBER: _ClassVar[int]
    points: _containers.RepeatedScalarFieldContainer[float]
    radius: float
    dim: int
    def __init__(self, points: _Optional[_Iterable[float]] = ..., radius: _Optional[float] = ..., dim: _Optional[int] = ...) -> None: ...

class ReferenceRequest(_message.Message):
    __slots__ = ("from_obstacles", "points", "weights")
    class WeightsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    FROM_OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    WEIGHTS_FIELD_NUMBER: _ClassVar[int]
    from_obstacles: ObstacleReferenceLaw
    points: _containers.RepeatedScalarFieldContainer[str]
    weights: _containers.ScalarMap[str, float]
    def __init__(self, from_obstacles: _Optional[_Union[ObstacleReferenceLaw, _Mapping]] = ..., points: _Optional[_Iterable[str]] = ..., weights: _Optional[_Mapping[str, float]] = ...) -> None: ...

class ObstacleReferenceLaw(_message.Message):
    __slots__ = ("d_influence", "d_safe", "v_max", "profile", "point_speed_limits")
    class PointSpeedLimitsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    D_INFLUENCE_FIELD_NUMBER: _ClassVar[int]
    D_SAFE_FIELD_NUMBER: _ClassVar[int]
    V_MAX_FIELD_NUMBER: _ClassVar[int]
    PROFILE_FIELD_NUMBER: _ClassVar[int]
    POINT_SPEED_LIMITS_FIELD_NUMBER: _ClassVar[int]
    d_influence: float
    d_safe: float
    v_max: float
    profile: str
    point_speed_limits: _containers.ScalarMap[str, float]
    def __init__(self, d_influence: _Optional[float] = ..., d_safe: _Optional[float] = ..., v_max: _Optional[float] = ..., profile: _Optional[str] = ..., point_speed_limits: _Optional[_Mapping[str, float]] = ...) -> None: ...

class World(_message.Message):
    __slots__ = ("name", "stamp", "frame", "obstacles", "seq")
    NAME_FIELD_NUMBER: _ClassVar[int]
    STAMP_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    name: str
    stamp: float
    frame: str
    obstacles: _containers.RepeatedCompositeFieldContainer[Obstacle]
    seq: int
    def __init__(self, name: _Optional[str] = ..., stamp: _Optional[float] = ..., frame: _Optional[str] = ..., obstacles: _Optional[_Iterable[_Union[Obstacle, _Mapping]]] = ..., seq: _Optional[int] = ...) -> None: ...

class WorldsInfo(_message.Message):
    __slots__ = ("server_id", "stamp", "max_age", "skew", "worlds", "received", "accepted", "dropped", "refused")
    SERVER_ID_FIELD_NUMBER: _ClassVar[int]
    STAMP_FIELD_NUMBER: _ClassVar[int]
    MAX_AGE_FIELD_NUMBER: _ClassVar[int]
    SKEW_FIELD_NUMBER: _ClassVar[int]
    WORLDS_FIELD_NUMBER: _ClassVar[int]
    RECEIVED_FIELD_NUMBER: _ClassVar[int]
    ACCEPTED_FIELD_NUMBER: _ClassVar[int]
    DROPPED_FIELD_NUMBER: _ClassVar[int]
    REFUSED_FIELD_NUMBER: _ClassVar[int]
    server_id: str
    stamp: float
    max_age: float
    skew: float
    worlds: _containers.RepeatedCompositeFieldContainer[WorldStatus]
    received: int
    accepted: int
    dropped: int
    refused: int
    def __init__(self, server_id: _Optional[str] = ..., stamp: _Optional[float] = ..., max_age: _Optional[float] = ..., skew: _Optional[float] = ..., worlds: _Optional[_Iterable[_Union[WorldStatus, _Mapping]]] = ..., received: _Optional[int] = ..., accepted: _Optional[int] = ..., dropped: _Optional[int] = ..., refused: _Optional[int] = ...) -> None: ...

class WorldStatus(_message.Message):
    __slots__ = ("name", "usable", "error", "stamp", "seq", "age", "lag", "obstacles", "frame", "received", "accepted", "dropped", "refused")
    NAME_FIELD_NUMBER: _ClassVar[int]
    USABLE_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    STAMP_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    AGE_FIELD_NUMBER: _ClassVar[int]
    LAG_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    RECEIVED_FIELD_NUMBER: _ClassVar[int]
    ACCEPTED_FIELD_NUMBER: _ClassVar[int]
    DROPPED_FIELD_NUMBER: _ClassVar[int]
    REFUSED_FIELD_NUMBER: _ClassVar[int]
    name: str
    usable: bool
    error: str
    stamp: float
    seq: int
    age: float
    lag: float
    obstacles: int
    frame: str
    received: int
    accepted: int
    dropped: int
    refused: int
    def __init__(self, name: _Optional[str] = ..., usable: _Optional[bool] = ..., error: _Optional[str] = ..., stamp: _Optional[float] = ..., seq: _Optional[int] = ..., age: _Optional[float] = ..., lag: _Optional[float] = ..., obstacles: _Optional[int] = ..., frame: _Optional[str] = ..., received: _Optional[int] = ..., accepted: _Optional[int] = ..., dropped: _Optional[int] = ..., refused: _Optional[int] = ...) -> None: ...

class Constraints(_message.Message):
    __slots__ = ("collision", "influence_distance", "safety_distance", "damper_gain", "link_radius", "position_limits", "position_gain", "recovery_fraction", "dt", "qddot_max", "qdot_previous", "link_radii", "self_collision", "blocked_ratio", "blocked_zone")
    COLLISION_FIELD_NUMBER: _ClassVar[int]
    INFLUENCE_DISTANCE_FIELD_NUMBER: _ClassVar[int]
    SAFETY_DISTANCE_FIELD_NUMBER: _ClassVar[int]
    DAMPER_GAIN_FIELD_NUMBER: _ClassVar[int]
    LINK_RADIUS_FIELD_NUMBER: _ClassVar[int]
    POSITION_LIMITS_FIELD_NUMBER: _ClassVar[int]
    POSITION_GAIN_FIELD_NUMBER: _ClassVar[int]
    RECOVERY_FRACTION_FIELD_NUMBER: _ClassVar[int]
    DT_FIELD_NUMBER: _ClassVar[int]
    QDDOT_MAX_FIELD_NUMBER: _ClassVar[int]
    QDOT_PREVIOUS_FIELD_NUMBER: _ClassVar[int]
    LINK_RADII_FIELD_NUMBER: _ClassVar[int]
    SELF_COLLISION_FIELD_NUMBER: _ClassVar[int]
    BLOCKED_RATIO_FIELD_NUMBER: _ClassVar[int]
    BLOCKED_ZONE_FIELD_NUMBER: _ClassVar[int]
    collision: bool
    influence_distance: float
    safety_distance: float
    damper_gain: float
    link_radius: float
    position_limits: bool
    position_gain: float
    recovery_fraction: float
    dt: float
    qddot_max: _containers.RepeatedScalarFieldContainer[float]
    qdot_previous: _containers.RepeatedScalarFieldContainer[float]
    link_radii: _containers.RepeatedCompositeFieldContainer[LinkRadius]
    self_collision: bool
    blocked_ratio: float
    blocked_zone: float
    def __init__(self, collision: _Optional[bool] = ..., influence_distance: _Optional[float] = ..., safety_distance: _Optional[float] = ..., damper_gain: _Optional[float] = ..., link_radius: _Optional[float] = ..., position_limits: _Optional[bool] = ..., position_gain: _Optional[float] = ..., recovery_fraction: _Optional[float] = ..., dt: _Optional[float] = ..., qddot_max: _Optional[_Iterable[float]] = ..., qdot_previous: _Optional[_Iterable[float]] = ..., link_radii: _Optional[_Iterable[_Union[LinkRadius, _Mapping]]] = ..., self_collision: _Optional[bool] = ..., blocked_ratio: _Optional[float] = ..., blocked_zone: _Optional[float] = ...) -> None: ...

class LinkRadius(_message.Message):
    __slots__ = ("link", "radius")
    LINK_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    link: str
    radius: float
    def __init__(self, link: _Optional[str] = ..., radius: _Optional[float] = ...) -> None: ...

class LockedJoint(_message.Message):
    __slots__ = ("name", "position")
    NAME_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    name: str
    position: float
    def __init__(self, name: _Optional[str] = ..., position: _Optional[float] = ...) -> None: ...

class RobotInfo(_message.Message):
    __slots__ = ("name", "dof", "joint_names", "q_min", "q_max", "qdot_max", "control_points", "ee_task_size", "ee_point", "unseen_joints", "ee_frame", "continuous", "locked_joints", "segments", "link_radii")
    NAME_FIELD_NUMBER: _ClassVar[int]
    DOF_FIELD_NUMBER: _ClassVar[int]
    JOINT_NAMES_FIELD_NUMBER: _ClassVar[int]
    Q_MIN_FIELD_NUMBER: _ClassVar[int]
    Q_MAX_FIELD_NUMBER: _ClassVar[int]
    QDOT_MAX_FIELD_NUMBER: _ClassVar[int]
    CONTROL_POINTS_FIELD_NUMBER: _ClassVar[int]
    EE_TASK_SIZE_FIELD_NUMBER: _ClassVar[int]
    EE_POINT_FIELD_NUMBER: _ClassVar[int]
    UNSEEN_JOINTS_FIELD_NUMBER: _ClassVar[int]
    EE_FRAME_FIELD_NUMBER: _ClassVar[int]
    CONTINUOUS_FIELD_NUMBER: _ClassVar[int]
    LOCKED_JOINTS_FIELD_NUMBER: _ClassVar[int]
    SEGMENTS_FIELD_NUMBER: _ClassVar[int]
    LINK_RADII_FIELD_NUMBER: _ClassVar[int]
    name: str
    dof: int
    joint_names: _containers.RepeatedScalarFieldContainer[str]
    q_min: _containers.RepeatedScalarFieldContainer[float]
    q_max: _containers.RepeatedScalarFieldContainer[float]
    qdot_max: _containers.RepeatedScalarFieldContainer[float]
    control_points: _containers.RepeatedScalarFieldContainer[str]
    ee_task_size: int
    ee_point: str
    unseen_joints: _containers.RepeatedScalarFieldContainer[str]
    ee_frame: str
    continuous: _containers.RepeatedScalarFieldContainer[bool]
    locked_joints: _containers.RepeatedCompositeFieldContainer[LockedJoint]
    segments: _containers.RepeatedScalarFieldContainer[str]
    link_radii: _containers.RepeatedCompositeFieldContainer[LinkRadius]
    def __init__(self, name: _Optional[str] = ..., dof: _Optional[int] = ..., joint_names: _Optional[_Iterable[str]] = ..., q_min: _Optional[_Iterable[float]] = ..., q_max: _Optional[_Iterable[float]] = ..., qdot_max: _Optional[_Iterable[float]] = ..., control_points: _Optional[_Iterable[str]] = ..., ee_task_size: _Optional[int] = ..., ee_point: _Optional[str] = ..., unseen_joints: _Optional[_Iterable[str]] = ..., ee_frame: _Optional[str] = ..., continuous: _Optional[_Iterable[bool]] = ..., locked_joints: _Optional[_Iterable[_Union[LockedJoint, _Mapping]]] = ..., segments: _Optional[_Iterable[str]] = ..., link_radii: _Optional[_Iterable[_Union[LinkRadius, _Mapping]]] = ...) -> None: ...

class FkRequest(_message.Message):
    __slots__ = ("q", "seq")
    Q_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    q: _containers.RepeatedScalarFieldContainer[float]
    seq: int
    def __init__(self, q: _Optional[_Iterable[float]] = ..., seq: _Optional[int] = ...) -> None: ...

class NamedPoint(_message.Message):
    __slots__ = ("name", "position")
    NAME_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    name: str
    position: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, name: _Optional[str] = ..., position: _Optional[_Iterable[float]] = ...) -> None: ...

class Segment(_message.Message):
    __slots__ = ("name", "start", "end")
    NAME_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    END_FIELD_NUMBER: _ClassVar[int]
    name: str
    start: _containers.RepeatedScalarFieldContainer[float]
    end: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, name: _Optional[str] = ..., start: _Optional[_Iterable[float]] = ..., end: _Optional[_Iterable[float]] = ...) -> None: ...

class FkResponse(_message.Message):
    __slots__ = ("seq", "points", "segments", "ee_pose")
    SEQ_FIELD_NUMBER: _ClassVar[int]
    POINTS_FIELD_NUMBER: _ClassVar[int]
    SEGMENTS_FIELD_NUMBER: _ClassVar[int]
    EE_POSE_FIELD_NUMBER: _ClassVar[int]
    seq: int
    points: _containers.RepeatedCompositeFieldContainer[NamedPoint]
    segments: _containers.RepeatedCompositeFieldContainer[Segment]
    ee_pose: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, seq: _Optional[int] = ..., points: _Optional[_Iterable[_Union[NamedPoint, _Mapping]]] = ..., segments: _Optional[_Iterable[_Union[Segment, _Mapping]]] = ..., ee_pose: _Optional[_Iterable[float]] = ...) -> None: ...

class StepState(_message.Message):
    __slots__ = ("robot", "client_id", "seq", "stamp", "q", "qdot", "status", "task_scale", "active_constraints", "active_bounds", "references", "obstacles", "ee_velocity", "world", "world_stamp", "world_seq", "world_age", "skipped", "solve_time_us")
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    STAMP_FIELD_NUMBER: _ClassVar[int]
    Q_FIELD_NUMBER: _ClassVar[int]
    QDOT_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    TASK_SCALE_FIELD_NUMBER: _ClassVar[int]
    ACTIVE_CONSTRAINTS_FIELD_NUMBER: _ClassVar[int]
    ACTIVE_BOUNDS_FIELD_NUMBER: _ClassVar[int]
    REFERENCES_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    EE_VELOCITY_FIELD_NUMBER: _ClassVar[int]
    WORLD_FIELD_NUMBER: _ClassVar[int]
    WORLD_STAMP_FIELD_NUMBER: _ClassVar[int]
    WORLD_SEQ_FIELD_NUMBER: _ClassVar[int]
    WORLD_AGE_FIELD_NUMBER: _ClassVar[int]
    SKIPPED_FIELD_NUMBER: _ClassVar[int]
    SOLVE_TIME_US_FIELD_NUMBER: _ClassVar[int]
    robot: str
    client_id: str
    seq: int
    stamp: float
    q: _containers.RepeatedScalarFieldContainer[float]
    qdot: _containers.RepeatedScalarFieldContainer[float]
    status: Status
    task_scale: float
    active_constraints: _containers.RepeatedScalarFieldContainer[str]
    active_bounds: _containers.RepeatedScalarFieldContainer[int]
    references: _containers.RepeatedCompositeFieldContainer[Term]
    obstacles: _containers.RepeatedCompositeFieldContainer[Obstacle]
    ee_velocity: _containers.RepeatedScalarFieldContainer[float]
    world: str
    world_stamp: float
    world_seq: int
    world_age: float
    skipped: int
    solve_time_us: float
    def __init__(self, robot: _Optional[str] = ..., client_id: _Optional[str] = ..., seq: _Optional[int] = ..., stamp: _Optional[float] = ..., q: _Optional[_Iterable[float]] = ..., qdot: _Optional[_Iterable[float]] = ..., status: _Optional[_Union[Status, str]] = ..., task_scale: _Optional[float] = ..., active_constraints: _Optional[_Iterable[str]] = ..., active_bounds: _Optional[_Iterable[int]] = ..., references: _Optional[_Iterable[_Union[Term, _Mapping]]] = ..., obstacles: _Optional[_Iterable[_Union[Obstacle, _Mapping]]] = ..., ee_velocity: _Optional[_Iterable[float]] = ..., world: _Optional[str] = ..., world_stamp: _Optional[float] = ..., world_seq: _Optional[int] = ..., world_age: _Optional[float] = ..., skipped: _Optional[int] = ..., solve_time_us: _Optional[float] = ...) -> None: ...
