"""Rerun recordings of a run, to a file and/or live to a viewer: static MJCF geometry,
buffered columns per flush.

World frame. The recording speaks Fossen like the rest of the API: the
``world`` entity is NED (x north, y east, z down), declared with
``rr.ViewCoordinates.RIGHT_HAND_Z_DOWN`` so the viewer puts depth downward
and a view from above reads like a map (north up, east right). The vehicle
entity ``world/<body>`` carries the FRD body pose from η; its MJCF geometry
hangs under ``world/<body>/mjcf`` (FLU, see ``scene``).

Entities (``n`` = thrusters, names from ``thruster_names``)::

    world                       ViewCoordinates (static)
    world/<body>                Transform3D per step (from eta)
    world/<body>/mjcf/<geom>    Boxes3D | Ellipsoids3D | Capsules3D | Cylinders3D | Mesh3D (static)
    world/<body>/mjcf/thrusters Points3D at the thruster sites (static); colours, radii, labels at the first
                                step and at each diagnosis change (red, larger, "<name> <fault kind>" if faulty)
    world/<body>/mjcf/thrust    Arrows3D along each site's x axis, length thrust × force_scale
    world/<body>/marker         Points3D at the body origin, a fixed size on screen (static)
    world/trail                 LineStrips3D, one segment per step (the blueprint shows all past ones)
    world/<body>/current        Arrows3D above the vehicle: the NED current turned into FRD, × current_scale
    world/current               Arrows3D from the vehicle, every 10th step: the NED current sized for the
                                whole-path view (``Recorder.scene_current_scale``)
    world/path, world/obstacles LineStrips3D, Cylinders3D (static, ``log_scene``)
    state/euler_rad, state/nu, state/current_mps                       Scalars
                                (position only in the 3D view: every per-step entity adds ~20 B/step of index columns)
    telemetry/voltage_V, telemetry/current_A, telemetry/speed_rps      Scalars (n series)
    thrust/thrust_N, thrust/command                                    Scalars (n series)
    error/cross_track_error_m                                          Scalars
    control/heading_ref_rad, control/fuzzy_output, control/tau         Scalars
    diagnosis/class, diagnosis/typicality                              Scalars (n series)
    diagnosis/legend            TextDocument: class index → fault kind (static)
    series/<key>                Scalars for any other key given to ``append``
    events                      TextLog from ``add_event``, with fault_kind, severity, effectiveness where given
    events/diagnosis            TextLog each time a thruster's diagnosed class changes

Timelines: ``sim_time`` (duration, s) and ``step`` (sequence, the count of
``append`` calls). ``log_time`` is disabled so the data is a function of the
input alone.

Modules: ``recorder`` (the stateful ``Recorder``), ``blueprint`` (view
layout: the whole path and a follow view), ``scene`` (static vehicle, path,
obstacles), ``series`` (step buffers and the columns a flush sends),
``events`` (the event table), ``entities`` (paths, timelines, shared
conversions), ``live`` (checked gRPC endpoints, a spawned viewer).
"""

from twin.record.blueprint import blueprint
from twin.record.recorder import Recorder

__all__ = ["Recorder", "blueprint"]
