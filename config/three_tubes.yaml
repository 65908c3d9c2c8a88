# Three nested NiTi tubes for the rig's next experiments: the paper's two tubes (Bai & Xing 2012,
# Table I #2 and #3, Table II materials: E 70 GPa, G 23 GPa) with a third inside #3's 1.2 mm bore:
# a superelastic NiTi tube of 1.0 mm outer diameter and 0.15 mm wall (a stock size: bore 0.7 mm),
# precurved to 10 1/m over its distal 50 mm (bending strain OD kappa / 2 = 0.5 %, far inside NiTi's
# 8 %). Density 6450 kg/m^3 (NiTi), for the tubes' own weight under gravity.
# SI units throughout: m, rad, Pa, 1/m, kg/m^3. Tubes outermost first (tubes.names); each has its
# own translation range; the outer tube is fixed to the frame (range [0, 0]). An inner tube's
# straight_length is what reaches back from its curved section to its carriage: it must reach the
# base plate at the largest translation (docs/model.md §14.1).
/**:
  ros__parameters:
    tubes:
      names: [outer, middle, inner]
      outer:
        outer_diameter: 2.591e-3      # m (catalogue #2)
        wall_thickness: 0.292e-3      # m
        youngs_modulus: 7.0e10        # Pa
        shear_modulus: 2.3e10         # Pa
        precurvature: 4.2372881356    # 1/m (1/0.236 m)
        precurvature_angle: 0.0       # rad
        curved_length: 0.2            # m
        straight_length: 0.0          # m
        transmission_length: 0.0      # m (0: rigid)
        translation_limits: [0.0, 0.0]
        density: 6450.0               # kg/m^3
      middle:
        outer_diameter: 1.600e-3      # m (catalogue #3)
        wall_thickness: 0.200e-3
        youngs_modulus: 7.0e10
        shear_modulus: 2.3e10
        precurvature: 3.4013605442    # 1/m (1/0.294 m)
        precurvature_angle: 0.0
        curved_length: 0.2
        straight_length: 0.15         # reaches the plate up to +0.15 m
        transmission_length: 0.0
        translation_limits: [-0.1, 0.1]
        density: 6450.0
      inner:
        outer_diameter: 1.000e-3      # m
        wall_thickness: 0.150e-3
        youngs_modulus: 7.0e10
        shear_modulus: 2.3e10
        precurvature: 10.0            # 1/m
        precurvature_angle: 0.0
        curved_length: 0.05
        straight_length: 0.3          # reaches the plate up to +0.15 m
        transmission_length: 0.0
        translation_limits: [-0.1, 0.1]
        density: 6450.0
