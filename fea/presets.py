"""Material presets: Mooney-Rivlin fits of printed TPU filaments, and the prototype's guess.

All fits: `fea.fit.fit_mooney_rivlin` with its defaults (points 1 < λ <= 2.0, stability
required for 0.7 <= λ <= 2.0 on uniaxial, equibiaxial and planar paths, ridge 1e-3 on
c20, c11, c02), bulk modulus 100 x the initial shear modulus. Data: averaged uniaxial tension
curves of the SoRoForge project (MacCurdy Lab, repository MacCurdyLab/SoRoForge, folder
``TPU Data/allData_n20/``, doi 10.1089/3dp.2023.0010), copied to ``fea/data/``. The stress
column is read as TRUE stress in MPa -- an assumption (see ``fea/data/README.md``).
The full record (data, model values, errors, extrapolation check) is ``fea/tpu_fits.json``;
the plot is ``docs/tpu_fit.png``. Reproduce with::

    spatwin fit-material fea/data/sainsmart-tpu-95a.csv fea/data/overture-tpu-95a.csv \\
        fea/data/ninjatek-ninjaflex-85a.csv --json fea/tpu_fits.json --plot docs/tpu_fit.png \\
        --source "SoRoForge (MacCurdy Lab), TPU Data/allData_n20, doi 10.1089/3dp.2023.0010"

``fea/tpu_fits.json`` is a material file: ``--material fea/tpu_fits.json:sainsmart-tpu-95a``
gives the unrounded fit (the presets below are its constants to 6 digits).

Caveats: only 3 data points lie in 1 < λ <= 2 (the first at λ ≈ 1.3), so the five constants
are fixed as much by the regularisation and stability constraints as by the data; the fits pass
through those points (rmse < 1e-4 MPa), and the first unfitted point above λ = 2 is matched
within 2-3.5 %. The initial shear modulus is an extrapolation below λ = 1.3, not a measurement.
The fits have c10 < 0 (softening data); they are strongly elliptic for principal stretches in
[0.5, 2.5] (checked in tests/test_material.py) but not for all stretches beyond that. Their
Drucker range (d²W/dλ² > 0 on the uniaxial, equibiaxial and planar paths; ``tpu_fits.json``,
``drucker_stable_stretch_range``) is at least the searched λ in [0.2, 5] for both 95A fits and
[0.42, 3.59] for NinjaFlex 85A. The data are uniaxial only, so the fits say nothing measured
about biaxial behaviour (the source study notes the same); ``spatwin fit-material`` fits
equibiaxial and planar curves beside uniaxial ones when a lab has them (a ``mode`` column).

What the choice means for the actuator (the default `SPADesign`: 140 mm, 1.0 mm walls, 13
chambers; theta = 90 deg, default ``MeshSettings()`` (4 mm P2 tets), mixed u-p, 53,825 DOFs;
``spatwin fea --theta 90 --pmax 0.6 --steps 6 --material NAME``, 0.1 MPa levels; measured
2026-12-16 on the shared 2-core machine under load (load average ~13), all converged): tip
displacement at 0.6 MPa

=================  ========  ==================  ===============  ===========================
preset             mu0 MPa   |u| at 0.6 MPa, mm  (u_x, u_z) mm    solve s (Newton iterations)
=================  ========  ==================  ===============  ===========================
PROTOTYPE_TPU      4.00      70.3                (-10.1, -69.5)   218 (35)
TPU_85A_NINJAFLEX  6.15      36.3                (1.6, -36.2)     132 (23)
TPU_95A_SAINSMART  8.10      25.4                (2.6, -25.3)     142 (20)
TPU_95A_OVERTURE   13.46     13.2                (2.3, -12.9)     126 (18)
=================  ========  ==================  ===============  ===========================

The solve times are ~6x the quiet machine's (142 s against 23.1 s for TPU_95A,
``benchmarks/RESULTS.md``, "FEA solver"); the TPU_95A travel equals the one recorded there
(25.43 mm). The 4 mm mesh is within 1.4 % of the Richardson-extrapolated travel for TPU_95A
(same section, wall-size series). So the default 95A fit moves the tip ~25 mm, the range of
the source study's plots; the prototype's guessed constants, 2x softer, fold it far past
that.
"""

from __future__ import annotations

from fea.material import MooneyRivlin

__all__ = ["PROTOTYPE_TPU", "TPU_85A_NINJAFLEX", "TPU_95A", "TPU_95A_OVERTURE",
           "TPU_95A_SAINSMART"]

#: SainSmart TPU 95A fit: c10 = -1.21539, c01 = 5.26659, c20 = 0.0752090, c11 = 0.0305864,
#: c02 = 0.00853164 MPa; K = 100 mu0 = 810.2 MPa. Initial shear modulus mu0 = 8.10 MPa
#: (small-strain Young's modulus ~24 MPa). Fit: 3 points in [1.281, 1.844], rmse 3.5e-5 MPa,
#: max relative error 7e-6; first unfitted point (λ = 2.125) +2.2 %.
TPU_95A_SAINSMART = MooneyRivlin.from_mpa(
    c10=-1.21539, c01=5.26659, c20=0.0752090, c11=0.0305864, c02=0.00853164
)

#: Overture TPU 95A fit: c10 = -2.60741, c01 = 9.33785, c20 = 0.154417, c11 = 0.0589686,
#: c02 = 0.0144817 MPa; K = 100 mu0 = 1346 MPa. mu0 = 13.46 MPa (E ~40 MPa). Fit: 3 points in
#: [1.313, 1.939], rmse 5.1e-5 MPa, max relative error 6e-6; first unfitted point
#: (λ = 2.251) +3.4 %.
TPU_95A_OVERTURE = MooneyRivlin.from_mpa(
    c10=-2.60741, c01=9.33785, c20=0.154417, c11=0.0589686, c02=0.0144817
)

#: NinjaTek NinjaFlex 85A fit (softer grade, for comparison): c10 = 0.381641, c01 = 2.69387,
#: c20 = -0.00559751, c11 = -0.00213694, c02 = -0.000524472 MPa; K = 615.1 MPa;
#: mu0 = 6.15 MPa. Fit: 3 points in [1.313, 1.939], rmse 1.9e-6 MPa; first unfitted point
#: (λ = 2.252) -1.5 %.
TPU_85A_NINJAFLEX = MooneyRivlin.from_mpa(
    c10=0.381641, c01=2.69387, c20=-0.00559751, c11=-0.00213694, c02=-0.000524472
)

#: The default TPU preset: the SainSmart 95A fit (the softer of the two 95A filaments, closer to
#: the travel the printed actuators showed). mu0 = 8.10 MPa, about 2x the prototype's 4 MPa.
TPU_95A = TPU_95A_SAINSMART

#: NOT a fit: the constants of the earlier throw-away prototype (c10 = 1.5, c01 = 0.5 MPa,
#: K = 200 MPa; mu0 = 4 MPa), which gave ~31 mm tip travel at 0.6 MPa with 1.2 mm walls.
#: About 2x softer than any 95A curve above; kept so results can be compared with it.
PROTOTYPE_TPU = MooneyRivlin.from_mpa(c10=1.5, c01=0.5, bulk_modulus=200.0)

#: The material preset each design preset (`geometry.DESIGN_PRESETS`) is made for, by name
#: (``--material NAME``). Not a material, so not in ``__all__`` (`fea.material_file` takes
#: the names there as materials). The large-bending actuator needs the soft 85A grade to bend
#: past 90 deg at its 0.7 MPa (`geometry.presets`).
DESIGN_MATERIALS = {"default": "TPU_95A", "large-bending": "TPU_85A_NINJAFLEX"}

#: The maximum pressure (MPa) each design preset is made for, with its material above
#: (``spatwin fea --design NAME --material DESIGN_MATERIALS[NAME] --pmax P``): the source
#: study's 0.6 MPa for the default; 0.7 MPa for large-bending, where its 30 chambers turn
#: the tip past 90 deg on the default mesh, still mesh-converged (`geometry.presets`), inside
#: its wall-stress limit (`fea.pressure_limit`: 3.97 MPa at theta = 90).
DESIGN_P_MAX_MPA = {"default": 0.6, "large-bending": 0.7}
