#include "pyroclast/phase.h"

#include <cmath>

namespace pyroclast {

double henyey_greenstein(double mu, double g) {
    if (g == 0)
        return 1; // exactly: the isotropic default must leave earlier images' bits alone
    const double denom = 1 + g * g - 2 * g * mu;
    return (1 - g * g) / (denom * std::sqrt(denom));
}

double Phase::operator()(double mu) const {
    if (isotropic())
        return 1;
    return (1 - w) * henyey_greenstein(mu, g1) + w * henyey_greenstein(mu, g2);
}

bool Phase::isotropic() const { return (g1 == 0 || w == 1) && (g2 == 0 || w == 0); }

} // namespace pyroclast
