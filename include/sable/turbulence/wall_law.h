#ifndef sable_turbulence_wall_law_h
#define sable_turbulence_wall_law_h

namespace Sable
{
  /**
   * The standard wall function: the law of the wall u+ = y+ below the
   * crossing point y+* (11.06 for kappa = 0.41, B = 5.2) and the log law
   * u+ = ln(y+) / kappa + B above it. The computational boundary is taken to
   * lie a fixed distance delta off the physical wall, inside the log layer
   * (Kuzmin, Mierka and Turek 2007): the fluid slips on it (v.n = 0) under the
   * wall shear rho u_tau^2, and k, epsilon take their log-layer values there.
   * A fixed delta, not half the first cell, keeps the boundary problem the
   * same on every mesh, so a refinement study converges.
   */
  struct WallLaw
  {
    /** Von Karman constant. */
    double kappa = 0.41;
    /** Log-law intercept. */
    double intercept = 5.2;
    /** delta, in m. */
    double distance = 1e-3;
    /** Kinematic viscosity nu_f, in m^2/s. */
    double viscosity = 1.5e-5;

    /** y+* where the linear and the log law meet. */
    double
    crossing_y_plus() const;

    /**
     * The friction velocity u_tau (m/s) at which the law gives the
     * tangential speed @p speed (m/s, relative to the wall) at distance
     * delta.
     */
    double
    friction_velocity(const double speed) const;

    /** y+ = delta u_tau / nu. */
    double
    y_plus(const double friction_velocity) const
    {
      return distance * friction_velocity / viscosity;
    }
  };
} // namespace Sable

#endif
