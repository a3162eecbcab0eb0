/* sizeof of the structs a firmware allocates, as the sizes of symbols
 * (nm -S reads them from the cross-compiled object; never linked), so
 * the report's workspace formula is checked against the real layout:
 * the public, opaque sm_workspace and the library's private one. */
#include "sm_internal.h"

char sm_sizeof_workspace[sizeof(sm_workspace)];
char sm_sizeof_workspace_layout[sizeof(sm_ws)];
char sm_sizeof_mapper[sizeof(sm_mapper)];
char sm_sizeof_decoder[sizeof(sm_decoder)];
char sm_sizeof_frame[sizeof(sm_frame)];
char sm_sizeof_rig[sizeof(sm_rig)];

/* The limits this object was built with, the same way. */
char sm_value_max_cone_cells[SM_MAX_CONE_CELLS];
char sm_value_max_dist_bins[SM_MAX_DIST_BINS];
char sm_value_max_sensors[SM_MAX_SENSORS];
