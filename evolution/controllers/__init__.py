"""Controllers: genome + body -> desired joint velocities, one step at a time.

* :mod:`.neural` — the thesis' three-layer network controller (§7.2), with :mod:`.network`
  (genome layout), :mod:`.output` (the 27-node output, §7.2.3), :mod:`.policy` (the fused
  hot loop), :mod:`.inputs` (what each of the five variants sees, §7.2.4) and
  :mod:`.encoding` (weighted qualitative encoding, §7.2.1–7.2.2);
* :mod:`.cpg` — the force-animation controllers ``cpg`` and ``hybrid`` (§8.6.4);
* :mod:`.limits` — per-DOF joint limits;
* :mod:`.factory` — ``make_controller``: the controller of a variant, whatever kind.
"""
