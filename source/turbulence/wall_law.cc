#include <sable/turbulence/wall_law.h>

#include <algorithm>
#include <cmath>

namespace Sable
{
  double
  WallLaw::crossing_y_plus() const
  {
    // y = ln(y) / kappa + B by fixed point, which contracts for y > 1/kappa.
    double y = 11.;
    for (unsigned int i = 0; i < 100; ++i)
      y = std::log(y) / kappa + intercept;
    return y;
  }

  double
  WallLaw::friction_velocity(const double speed) const
  {
    if (!(speed > 0))
      return 0.;
    // Linear sublayer first; it holds while y+ stays below the crossing.
    const double linear = std::sqrt(speed * viscosity / distance);
    if (y_plus(linear) <= crossing_y_plus())
      return linear;
    // Log law: f(u) = u (ln(delta u / nu) / kappa + B) - speed is increasing
    // and convex; the linear guess lies below the root, so the first Newton
    // step lands above it and the rest decrease monotonically onto it.
    double u = linear;
    for (unsigned int i = 0; i < 50; ++i)
      {
        const double lg = std::log(distance * u / viscosity) / kappa;
        const double f  = u * (lg + intercept) - speed;
        const double df = lg + intercept + 1. / kappa;
        const double du = f / df;
        u -= du;
        if (std::abs(du) < 1e-14 * u)
          break;
      }
    return u;
  }
} // namespace Sable
