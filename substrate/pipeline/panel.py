"""What a build adds for a panel (a design with a ``[panel]`` table): each part's own mask
artwork (roles ``part_mask_pdf_<id>``, e.g. ``part_mask_pdf_P03``) and the manifest's
``parts`` list and ``panel`` facts. Called from the mask stage."""

from __future__ import annotations

from typing import Any

from registration.artwork import write_pdf
from registration.panel import part_fiducial_ids
from registration.panel_mask import part_artworks

from .context import BuildContext

__all__ = ["panel_outputs", "SERIAL_LABELS"]

#: how the serial labels are made (the manifest's panel.serial_labels)
SERIAL_LABELS = ("printed on the mask artwork, not engraved: each part's first print line, "
                 "in its own margin along its top edge, starts with its serial (on the panel "
                 "artwork and on the part's own)")


def panel_outputs(ctx: BuildContext, fids: list) -> None:
    """Each part's mask PDF, and the manifest's ``parts`` and ``panel`` entries."""
    design, m = ctx.design, ctx.options.mask
    panel = design.panel
    w, h = panel.part.size_mm
    parts: list[dict[str, Any]] = []
    for p, art, _, _ in part_artworks(design, m):
        path = write_pdf(art, ctx.path(f"{ctx.stem}_mask_{p.id}.pdf"))
        role = f"part_mask_pdf_{p.id}"
        ctx.add(role, path, f"mask artwork of part {p.id} alone (serial {p.serial}), page = "
                f"part {w:g} x {h:g} mm, toner side {m.toner_side}; print at 100 % / actual "
                "size", part=p.id, serial=p.serial)
        parts.append({**p.to_dict(), "fiducials": part_fiducial_ids(fids, p.id),
                      "dimples": panel.part.dimple_count, "mask_pdf_role": role})
    ctx.extra["panel"] = {**panel.facts(), "serial_labels": SERIAL_LABELS,
                          "panel_marks": [f.id for f in fids if "." not in f.id]}
    ctx.extra["parts"] = parts
