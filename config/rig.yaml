# The paper's rig (Bai & Xing 2012): Table I tube #2 outer, tube #3 inner, Table II materials.
# SI units throughout: m, rad, Pa, 1/m. Precurvatures are 1/0.236 m and 1/0.294 m.
# Tube parameters sit under the wildcard so every node and tool reads the same tubes;
# node sections (e.g. /ctr_model:) may add or override parameters, as ROS does.
/**:
  ros__parameters:
    tubes:
      outer:
        outer_diameter: 2.591e-3      # m
        wall_thickness: 0.292e-3      # m
        youngs_modulus: 7.0e10        # Pa
        shear_modulus: 2.3e10         # Pa
        precurvature: 4.2372881356       # 1/m
        precurvature_angle: 0.0       # rad, direction of the precurvature in the tube's own frame
        curved_length: 0.2            # m, distal curved section
        straight_length: 0.0          # m, proximal straight section
        transmission_length: 0.0      # m, straight length between actuator and base plate (0: rigid)
      inner:
        outer_diameter: 1.600e-3
        wall_thickness: 0.200e-3
        youngs_modulus: 7.0e10
        shear_modulus: 2.3e10
        precurvature: 3.4013605442
        precurvature_angle: 0.0
        curved_length: 0.2
        straight_length: 0.0
        transmission_length: 0.0
    translation_limits: [-0.1, 0.1]   # m, inner tube translation (ball screw end stops)
