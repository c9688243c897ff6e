// The certificates of certificate.h for the sizes the library uses (V = 4, V = 3), compiled here
// once (the header declares them extern).
#include "sos/certificate.h"

namespace sospnp::detail {

SOSPNP_CERTIFICATE_INSTANCES()

}  // namespace sospnp::detail
