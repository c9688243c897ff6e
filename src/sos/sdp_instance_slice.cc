// The interior-point SDP solver of sos/sdp.h compiled once for Algorithm 2 (sos/slices.cc):
// SdpSolver<6, 7, 6>, the 6x6 SDP of one slice. sdp.h declares this instantiation extern, so
// no other file compiles the solver's loop again.
#include "sos/sdp.h"

namespace sospnp::detail {

template class SdpSolver<6, 7, 6>;

}  // namespace sospnp::detail
