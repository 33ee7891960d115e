# Copies idl/magcal.idl to the build dir for fastddsgen 2.3, renaming two identifiers that its
# parser rejects (the wire is unchanged: @final XCDR1 carries no member names):
# - `set` (CalibrationParams.set, CompareLeg.set) is a keyword in fastddsgen's grammar
#   ("mismatched input 'set' expecting ID");
# - `idl_version` (Status) collides case-insensitively with the constant IDL_VERSION, which
#   OMG IDL 4.2 §7.2.3 forbids ("magcal::idl_version is already defined").
# Run with -DIN=... -DOUT=...
file(READ ${IN} idl)
string(REGEX REPLACE "ParamSet set;" "ParamSet set_;" idl "${idl}")
string(REGEX REPLACE "([ \t])idl_version;" "\\1idl_version_;" idl "${idl}")
file(WRITE ${OUT}.tmp "${idl}")
file(COPY_FILE ${OUT}.tmp ${OUT} ONLY_IF_DIFFERENT)
