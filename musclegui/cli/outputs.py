"""The files a run writes besides the fibres and its report: the extras (--directions, --febio,
--abaqus, --tubes, --architecture, --plots) and the suggested guides of --auto-guides."""

from __future__ import annotations

from pathlib import Path

from .args import GRID_STEP_MM, TUBE_RADIUS_MM


def _write_extras(args, result, fe_mesh, space: str, batch) -> None:
    """The extra output files (--directions, --febio, --abaqus, --tubes, --architecture, --plots), into the run's write batch."""
    from ..core.analysis import fibre_field
    from ..core.io.mesh_files import write_polydata

    mesh_field = fibre_field.direction_mesh(result, fe_mesh) if fe_mesh is not None else None
    if args.directions is not None:
        data = mesh_field if mesh_field is not None else fibre_field.direction_grid(result,
                                                                                    args.grid_step or GRID_STEP_MM)
        fibre_field.write_directions(args.directions, data, space=space, batch=batch)
    if args.febio is not None or args.abaqus is not None:
        from ..core.analysis.fe_export import write_abaqus, write_febio

        if args.febio is not None:
            write_febio(args.febio, mesh_field, mat_axis=args.febio_mat_axis, batch=batch)
        if args.abaqus is not None:
            write_abaqus(args.abaqus, mesh_field, batch=batch)
    if args.tubes is not None:
        tubes = fibre_field.fibre_tubes(result, args.tube_radius or TUBE_RADIUS_MM)
        write_polydata(args.tubes, tubes, space=space, batch=batch)
    if args.architecture is None and args.plots is None:
        return
    from ..core.analysis.architecture import CSV_COLUMNS, architecture, architecture_rows

    case = result.checked_case
    arch = architecture(result, case)    # once, for the table and the plots
    if args.architecture is not None:
        import csv
        from io import StringIO

        from ..core.io.atomic import atomic_write

        text = StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        writer.writerows(architecture_rows(result, arch))
        with atomic_write(args.architecture, batch) as tmp:
            tmp.write_text(text.getvalue())
    if args.plots is not None:
        from ..core.analysis.architecture_plots import write_architecture_plot

        name = case.folder.name if case is not None and case.folder is not None else ""
        write_architecture_plot(args.plots, arch, name, batch)



def _suggest(case, folder: Path, count: int, segments: int):
    """The case with suggested guides in place of its own, and their files (DIR/suggested/f#.vtk), not yet written."""
    from dataclasses import replace

    from ..core.errors import Notice
    from ..core.method.suggest import suggest_guides

    guides = suggest_guides(case, count=count, segments=segments)
    where = folder / "suggested"
    paths = [where / f"f{i}.vtk" for i in range(count)]
    replaced = f" in place of the folder's {len(case.guides)}" if case.guides else ""
    notice = Notice("guides-suggested", f"decomposed with {count} suggested guide fibres{replaced}; they are "
                                        f"in {where}")
    return replace(case, guides=guides, guide_paths=paths, notices=[*case.notices, notice])



def _write_suggestions(case) -> None:
    """Write the suggested guides to their files; remove older suggestions of more guides (ours)."""
    from ..core.io.mesh_files import polyline_polydata, write_polydata

    where = case.guide_paths[0].parent
    where.mkdir(exist_ok=True)
    for guide, path in zip(case.guides, case.guide_paths):
        write_polydata(path, polyline_polydata(guide), space=case.space or "LPS")
    for stale in where.glob("f*.vtk"):
        if stale.stem[1:].isdigit() and int(stale.stem[1:]) >= len(case.guides):
            stale.unlink()

