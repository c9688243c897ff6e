// Newton on the sphere (sphere_newton.h) for the two sizes the library uses, compiled here once
// (the header declares them extern).
#include "sos/sphere_newton.h"

namespace sospnp::detail {

template Eigen::Matrix<double, 4, 1> sphere_newton<4>(const QuarticForm<4>&, Eigen::Matrix<double, 4, 1>,
                                                      double*, int, double);
template Eigen::Matrix<double, 3, 1> sphere_newton<3>(const QuarticForm<3>&, Eigen::Matrix<double, 3, 1>,
                                                      double*, int, double);

}  // namespace sospnp::detail
