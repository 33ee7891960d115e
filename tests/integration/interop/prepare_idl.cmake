# Copies idl/magcal.idl to the build dir for fastddsgen 2.3, unmodified: the interop test proves
# that another vendor's generator accepts our IDL as it ships. (IDL contract v2 renamed the two
# identifiers fastddsgen 2.3 rejected: the member `set`, a keyword in its grammar, is now
# `param_set`; the constant IDL_VERSION, which collided case-insensitively with Status.idl_version
# (OMG IDL 4.2 §7.2.3), is now IDL_CONTRACT_VERSION.)
# Run with -DIN=... -DOUT=...
file(READ ${IN} idl)
file(WRITE ${OUT}.tmp "${idl}")
file(COPY_FILE ${OUT}.tmp ${OUT} ONLY_IF_DIFFERENT)
