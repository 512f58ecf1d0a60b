/* gdal_lazy.h - GDAL and PROJ reached through tables of function pointers
 * filled on first use (gdal_lazy.c), so libterrascene.so does not link
 * libgdal / libproj and a process that needs neither (render --scene,
 * --help, the plugin's dock) never maps them.
 *
 * An I/O-edge file includes it instead of GDAL's and PROJ's headers (it
 * includes them): from there on every listed name, e.g. GDALOpenEx, is a
 * macro for the table's member, (io_gdal_fns()->GDALOpenEx), so the call
 * sites stay as they were (a macro is not re-expanded inside its own
 * expansion).
 *
 * Rules for the files that include it:
 *   - every path that can reach a GDAL (PROJ) call goes first through
 *     io_gdal_need() (io_proj_need()), which loads the library and, when it
 *     cannot be loaded, records TRS_ERR_IO naming what was being done, the
 *     library and the loader's cause;
 *   - a new GDAL / PROJ function is added to IO_GDAL_FUNCS / IO_PROJ_FUNCS
 *     and to the #define list below (forgetting either one fails the
 *     build: libterrascene.so is linked with --no-undefined and without
 *     -lgdal / -lproj);
 *   - a table entry reached without the check still works when the library
 *     can be loaded (the accessor loads it); when it cannot, the entry is a
 *     stub that returns zero / NULL (a bug to fix, but no crash).
 *
 * X(name, kind): kind is the stub's return class, I (integer, enum,
 * pointer or void), D (double), C (PJ_COORD), F (PJ_FACTORS); gdal_lazy.c
 * checks each kind against the declaration at compile time.
 * GPL-2.0-or-later. */
#ifndef TRS_GDAL_LAZY_H
#define TRS_GDAL_LAZY_H

#include "trs_internal.h"

/* GDAL's headers use enumerators beyond int (wkbPoint25D...): not -Wpedantic clean. */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#endif
#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <ogr_api.h>
#include <ogr_srs_api.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include <proj.h>

#include <stdatomic.h>

/* GDAL / OGR / OSR / CPL / CSL / VSI: the functions the I/O files call. */
#define IO_GDAL_FUNCS(X) \
    X(CPLErrorReset, I) \
    X(CPLGetConfigOption, I) \
    X(CPLGetErrorHandlerUserData, I) \
    X(CPLGetLastErrorType, I) \
    X(CPLGetThreadLocalConfigOption, I) \
    X(CPLPopErrorHandler, I) \
    X(CPLPushErrorHandlerEx, I) \
    X(CPLSetThreadLocalConfigOption, I) \
    X(CPLStrdup, I) \
    X(CSLCount, I) \
    X(CSLDestroy, I) \
    X(CSLSetNameValue, I) \
    X(GDALAllRegister, I) \
    X(GDALClose, I) \
    X(GDALCreate, I) \
    X(GDALDatasetCommitTransaction, I) \
    X(GDALDatasetCreateLayer, I) \
    X(GDALDatasetExecuteSQL, I) \
    X(GDALDatasetGetLayer, I) \
    X(GDALDatasetGetLayerByName, I) \
    X(GDALDatasetGetLayerCount, I) \
    X(GDALDatasetReleaseResultSet, I) \
    X(GDALDatasetRollbackTransaction, I) \
    X(GDALDatasetStartTransaction, I) \
    X(GDALDatasetTestCapability, I) \
    X(GDALGetDatasetDriver, I) \
    X(GDALGetDriverByName, I) \
    X(GDALGetDriverCount, I) \
    X(GDALGetDriverShortName, I) \
    X(GDALGetFileList, I) \
    X(GDALGetGeoTransform, I) \
    X(GDALGetInternalHandle, I) \
    X(GDALGetRasterBand, I) \
    X(GDALGetRasterCount, I) \
    X(GDALGetRasterNoDataValue, D) \
    X(GDALGetRasterXSize, I) \
    X(GDALGetRasterYSize, I) \
    X(GDALGetSpatialRef, I) \
    X(GDALIdentifyDriverEx, I) \
    X(GDALOpenEx, I) \
    X(GDALRasterIO, I) \
    X(GDALSetGeoTransform, I) \
    X(GDALSetProjection, I) \
    X(GDALSetRasterColorInterpretation, I) \
    X(OGRGeometryTypeToName, I) \
    X(OGRGetGEOSVersion, I) \
    X(OGR_FD_GetFieldCount, I) \
    X(OGR_FD_GetFieldDefn, I) \
    X(OGR_FD_GetFieldIndex, I) \
    X(OGR_F_Create, I) \
    X(OGR_F_Destroy, I) \
    X(OGR_F_GetFID, I) \
    X(OGR_F_GetFieldAsDouble, D) \
    X(OGR_F_GetFieldAsInteger, I) \
    X(OGR_F_GetFieldAsString, I) \
    X(OGR_F_GetGeometryRef, I) \
    X(OGR_F_IsFieldSetAndNotNull, I) \
    X(OGR_F_SetFID, I) \
    X(OGR_F_SetFieldBinary, I) \
    X(OGR_F_SetFieldDouble, I) \
    X(OGR_F_SetFieldInteger, I) \
    X(OGR_F_SetFieldInteger64, I) \
    X(OGR_F_SetFieldNull, I) \
    X(OGR_F_SetFieldString, I) \
    X(OGR_F_SetGeometryDirectly, I) \
    X(OGR_Fld_Create, I) \
    X(OGR_Fld_Destroy, I) \
    X(OGR_Fld_GetNameRef, I) \
    X(OGR_Fld_GetPrecision, I) \
    X(OGR_Fld_GetType, I) \
    X(OGR_Fld_GetWidth, I) \
    X(OGR_Fld_SetWidth, I) \
    X(OGR_GT_Flatten, I) \
    X(OGR_GT_HasZ, I) \
    X(OGR_G_AddGeometryDirectly, I) \
    X(OGR_G_AddPoint, I) \
    X(OGR_G_AddPoint_2D, I) \
    X(OGR_G_CreateGeometry, I) \
    X(OGR_G_DestroyGeometry, I) \
    X(OGR_G_ExportToIsoWkb, I) \
    X(OGR_G_GetGeometryCount, I) \
    X(OGR_G_GetGeometryRef, I) \
    X(OGR_G_GetGeometryType, I) \
    X(OGR_G_GetLinearGeometry, I) \
    X(OGR_G_GetPointCount, I) \
    X(OGR_G_GetX, D) \
    X(OGR_G_GetY, D) \
    X(OGR_G_GetZ, D) \
    X(OGR_G_HasCurveGeometry, I) \
    X(OGR_G_Is3D, I) \
    X(OGR_G_IsEmpty, I) \
    X(OGR_G_IsValid, I) \
    X(OGR_G_SetPoint, I) \
    X(OGR_G_WkbSizeEx, I) \
    X(OGR_GetFieldTypeName, I) \
    X(OGR_L_CreateFeature, I) \
    X(OGR_L_CreateField, I) \
    X(OGR_L_GetFIDColumn, I) \
    X(OGR_L_GetFeature, I) \
    X(OGR_L_GetFeatureCount, I) \
    X(OGR_L_GetGeomType, I) \
    X(OGR_L_GetGeometryColumn, I) \
    X(OGR_L_GetLayerDefn, I) \
    X(OGR_L_GetName, I) \
    X(OGR_L_GetNextFeature, I) \
    X(OGR_L_GetSpatialRef, I) \
    X(OGR_L_ResetReading, I) \
    X(OGR_L_SetFeature, I) \
    X(OSRDestroySpatialReference, I) \
    X(OSRExportToWkt, I) \
    X(OSRExportToWktEx, I) \
    X(OSRGetAuthorityCode, I) \
    X(OSRGetAuthorityName, I) \
    X(OSRGetName, I) \
    X(OSRNewSpatialReference, I) \
    X(OSRSetAxisMappingStrategy, I) \
    X(OSRSetFromUserInput, I) \
    X(VSIFree, I)

/* PROJ: the functions io_crs.c calls. */
#define IO_PROJ_FUNCS(X) \
    X(proj_as_wkt, I) \
    X(proj_clone, I) \
    X(proj_context_create, I) \
    X(proj_context_destroy, I) \
    X(proj_context_errno_string, I) \
    X(proj_coord, C) \
    X(proj_create, I) \
    X(proj_create_crs_to_crs_from_pj, I) \
    X(proj_crs_get_coordinate_system, I) \
    X(proj_crs_get_geodetic_crs, I) \
    X(proj_crs_get_sub_crs, I) \
    X(proj_cs_get_axis_info, I) \
    X(proj_destroy, I) \
    X(proj_errno, I) \
    X(proj_errno_reset, I) \
    X(proj_factors, F) \
    X(proj_get_id_auth_name, I) \
    X(proj_get_id_code, I) \
    X(proj_get_source_crs, I) \
    X(proj_get_type, I) \
    X(proj_identify, I) \
    X(proj_int_list_destroy, I) \
    X(proj_is_crs, I) \
    X(proj_is_equivalent_to_with_ctx, I) \
    X(proj_list_destroy, I) \
    X(proj_list_get, I) \
    X(proj_list_get_count, I) \
    X(proj_log_func, I) \
    X(proj_log_level, I) \
    X(proj_normalize_for_visualization, I) \
    X(proj_torad, D) \
    X(proj_trans, C) \
    X(proj_trans_generic, I)

#define IO_LAZY_MEMBER(name, kind) __typeof__(name) *name;
/** The GDAL functions, each a pointer of its own declared type. */
typedef struct io_gdal_table {
    IO_GDAL_FUNCS(IO_LAZY_MEMBER)
} io_gdal_table;
/** The PROJ functions, each a pointer of its own declared type. */
typedef struct io_proj_table {
    IO_PROJ_FUNCS(IO_LAZY_MEMBER)
} io_proj_table;
#undef IO_LAZY_MEMBER

/** Load GDAL (libgdal, SONAME from the build; the test hook
 *  TRS_GDAL_SONAME in the environment overrides it) once per process,
 *  thread-safe.  TRS_OK, or TRS_ERR_IO with "<what>: GDAL could not be
 *  loaded (<cause>)" in @p ctx, <what> formatted from @p fmt ("reading
 *  parcels 'a.gpkg'"). */
int io_gdal_need(trs_ctx *ctx, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/** The same for PROJ (libproj; test hook TRS_PROJ_SONAME). */
int io_proj_need(trs_ctx *ctx, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* The tables: NULL until loaded; the slow path loads (or returns the
 * stubs when the library cannot be loaded). */
extern _Atomic(const io_gdal_table *) io_gdal_loaded;
extern _Atomic(const io_proj_table *) io_proj_loaded;
const io_gdal_table *io_gdal_fns_slow(void);
const io_proj_table *io_proj_fns_slow(void);

static inline const io_gdal_table *io_gdal_fns(void)
{
    const io_gdal_table *t = atomic_load_explicit(&io_gdal_loaded, memory_order_acquire);
    return t ? t : io_gdal_fns_slow();
}

static inline const io_proj_table *io_proj_fns(void)
{
    const io_proj_table *t = atomic_load_explicit(&io_proj_loaded, memory_order_acquire);
    return t ? t : io_proj_fns_slow();
}

#ifndef IO_LAZY_NO_REDIRECT
#define CPLErrorReset (io_gdal_fns()->CPLErrorReset)
#define CPLGetConfigOption (io_gdal_fns()->CPLGetConfigOption)
#define CPLGetErrorHandlerUserData (io_gdal_fns()->CPLGetErrorHandlerUserData)
#define CPLGetLastErrorType (io_gdal_fns()->CPLGetLastErrorType)
#define CPLGetThreadLocalConfigOption (io_gdal_fns()->CPLGetThreadLocalConfigOption)
#define CPLPopErrorHandler (io_gdal_fns()->CPLPopErrorHandler)
#define CPLPushErrorHandlerEx (io_gdal_fns()->CPLPushErrorHandlerEx)
#define CPLSetThreadLocalConfigOption (io_gdal_fns()->CPLSetThreadLocalConfigOption)
#define CPLStrdup (io_gdal_fns()->CPLStrdup)
#define CSLCount (io_gdal_fns()->CSLCount)
#define CSLDestroy (io_gdal_fns()->CSLDestroy)
#define CSLSetNameValue (io_gdal_fns()->CSLSetNameValue)
#define GDALAllRegister (io_gdal_fns()->GDALAllRegister)
#define GDALClose (io_gdal_fns()->GDALClose)
#define GDALCreate (io_gdal_fns()->GDALCreate)
#define GDALDatasetCommitTransaction (io_gdal_fns()->GDALDatasetCommitTransaction)
#define GDALDatasetCreateLayer (io_gdal_fns()->GDALDatasetCreateLayer)
#define GDALDatasetExecuteSQL (io_gdal_fns()->GDALDatasetExecuteSQL)
#define GDALDatasetGetLayer (io_gdal_fns()->GDALDatasetGetLayer)
#define GDALDatasetGetLayerByName (io_gdal_fns()->GDALDatasetGetLayerByName)
#define GDALDatasetGetLayerCount (io_gdal_fns()->GDALDatasetGetLayerCount)
#define GDALDatasetReleaseResultSet (io_gdal_fns()->GDALDatasetReleaseResultSet)
#define GDALDatasetRollbackTransaction (io_gdal_fns()->GDALDatasetRollbackTransaction)
#define GDALDatasetStartTransaction (io_gdal_fns()->GDALDatasetStartTransaction)
#define GDALDatasetTestCapability (io_gdal_fns()->GDALDatasetTestCapability)
#define GDALGetDatasetDriver (io_gdal_fns()->GDALGetDatasetDriver)
#define GDALGetDriverByName (io_gdal_fns()->GDALGetDriverByName)
#define GDALGetDriverCount (io_gdal_fns()->GDALGetDriverCount)
#define GDALGetDriverShortName (io_gdal_fns()->GDALGetDriverShortName)
#define GDALGetFileList (io_gdal_fns()->GDALGetFileList)
#define GDALGetGeoTransform (io_gdal_fns()->GDALGetGeoTransform)
#define GDALGetInternalHandle (io_gdal_fns()->GDALGetInternalHandle)
#define GDALGetRasterBand (io_gdal_fns()->GDALGetRasterBand)
#define GDALGetRasterCount (io_gdal_fns()->GDALGetRasterCount)
#define GDALGetRasterNoDataValue (io_gdal_fns()->GDALGetRasterNoDataValue)
#define GDALGetRasterXSize (io_gdal_fns()->GDALGetRasterXSize)
#define GDALGetRasterYSize (io_gdal_fns()->GDALGetRasterYSize)
#define GDALGetSpatialRef (io_gdal_fns()->GDALGetSpatialRef)
#define GDALIdentifyDriverEx (io_gdal_fns()->GDALIdentifyDriverEx)
#define GDALOpenEx (io_gdal_fns()->GDALOpenEx)
#define GDALRasterIO (io_gdal_fns()->GDALRasterIO)
#define GDALSetGeoTransform (io_gdal_fns()->GDALSetGeoTransform)
#define GDALSetProjection (io_gdal_fns()->GDALSetProjection)
#define GDALSetRasterColorInterpretation (io_gdal_fns()->GDALSetRasterColorInterpretation)
#define OGRGeometryTypeToName (io_gdal_fns()->OGRGeometryTypeToName)
#define OGRGetGEOSVersion (io_gdal_fns()->OGRGetGEOSVersion)
#define OGR_FD_GetFieldCount (io_gdal_fns()->OGR_FD_GetFieldCount)
#define OGR_FD_GetFieldDefn (io_gdal_fns()->OGR_FD_GetFieldDefn)
#define OGR_FD_GetFieldIndex (io_gdal_fns()->OGR_FD_GetFieldIndex)
#define OGR_F_Create (io_gdal_fns()->OGR_F_Create)
#define OGR_F_Destroy (io_gdal_fns()->OGR_F_Destroy)
#define OGR_F_GetFID (io_gdal_fns()->OGR_F_GetFID)
#define OGR_F_GetFieldAsDouble (io_gdal_fns()->OGR_F_GetFieldAsDouble)
#define OGR_F_GetFieldAsInteger (io_gdal_fns()->OGR_F_GetFieldAsInteger)
#define OGR_F_GetFieldAsString (io_gdal_fns()->OGR_F_GetFieldAsString)
#define OGR_F_GetGeometryRef (io_gdal_fns()->OGR_F_GetGeometryRef)
#define OGR_F_IsFieldSetAndNotNull (io_gdal_fns()->OGR_F_IsFieldSetAndNotNull)
#define OGR_F_SetFID (io_gdal_fns()->OGR_F_SetFID)
#define OGR_F_SetFieldBinary (io_gdal_fns()->OGR_F_SetFieldBinary)
#define OGR_F_SetFieldDouble (io_gdal_fns()->OGR_F_SetFieldDouble)
#define OGR_F_SetFieldInteger (io_gdal_fns()->OGR_F_SetFieldInteger)
#define OGR_F_SetFieldInteger64 (io_gdal_fns()->OGR_F_SetFieldInteger64)
#define OGR_F_SetFieldNull (io_gdal_fns()->OGR_F_SetFieldNull)
#define OGR_F_SetFieldString (io_gdal_fns()->OGR_F_SetFieldString)
#define OGR_F_SetGeometryDirectly (io_gdal_fns()->OGR_F_SetGeometryDirectly)
#define OGR_Fld_Create (io_gdal_fns()->OGR_Fld_Create)
#define OGR_Fld_Destroy (io_gdal_fns()->OGR_Fld_Destroy)
#define OGR_Fld_GetNameRef (io_gdal_fns()->OGR_Fld_GetNameRef)
#define OGR_Fld_GetPrecision (io_gdal_fns()->OGR_Fld_GetPrecision)
#define OGR_Fld_GetType (io_gdal_fns()->OGR_Fld_GetType)
#define OGR_Fld_GetWidth (io_gdal_fns()->OGR_Fld_GetWidth)
#define OGR_Fld_SetWidth (io_gdal_fns()->OGR_Fld_SetWidth)
#define OGR_GT_Flatten (io_gdal_fns()->OGR_GT_Flatten)
#define OGR_GT_HasZ (io_gdal_fns()->OGR_GT_HasZ)
#define OGR_G_AddGeometryDirectly (io_gdal_fns()->OGR_G_AddGeometryDirectly)
#define OGR_G_AddPoint (io_gdal_fns()->OGR_G_AddPoint)
#define OGR_G_AddPoint_2D (io_gdal_fns()->OGR_G_AddPoint_2D)
#define OGR_G_CreateGeometry (io_gdal_fns()->OGR_G_CreateGeometry)
#define OGR_G_DestroyGeometry (io_gdal_fns()->OGR_G_DestroyGeometry)
#define OGR_G_ExportToIsoWkb (io_gdal_fns()->OGR_G_ExportToIsoWkb)
#define OGR_G_GetGeometryCount (io_gdal_fns()->OGR_G_GetGeometryCount)
#define OGR_G_GetGeometryRef (io_gdal_fns()->OGR_G_GetGeometryRef)
#define OGR_G_GetGeometryType (io_gdal_fns()->OGR_G_GetGeometryType)
#define OGR_G_GetLinearGeometry (io_gdal_fns()->OGR_G_GetLinearGeometry)
#define OGR_G_GetPointCount (io_gdal_fns()->OGR_G_GetPointCount)
#define OGR_G_GetX (io_gdal_fns()->OGR_G_GetX)
#define OGR_G_GetY (io_gdal_fns()->OGR_G_GetY)
#define OGR_G_GetZ (io_gdal_fns()->OGR_G_GetZ)
#define OGR_G_HasCurveGeometry (io_gdal_fns()->OGR_G_HasCurveGeometry)
#define OGR_G_Is3D (io_gdal_fns()->OGR_G_Is3D)
#define OGR_G_IsEmpty (io_gdal_fns()->OGR_G_IsEmpty)
#define OGR_G_IsValid (io_gdal_fns()->OGR_G_IsValid)
#define OGR_G_SetPoint (io_gdal_fns()->OGR_G_SetPoint)
#define OGR_G_WkbSizeEx (io_gdal_fns()->OGR_G_WkbSizeEx)
#define OGR_GetFieldTypeName (io_gdal_fns()->OGR_GetFieldTypeName)
#define OGR_L_CreateFeature (io_gdal_fns()->OGR_L_CreateFeature)
#define OGR_L_CreateField (io_gdal_fns()->OGR_L_CreateField)
#define OGR_L_GetFIDColumn (io_gdal_fns()->OGR_L_GetFIDColumn)
#define OGR_L_GetFeature (io_gdal_fns()->OGR_L_GetFeature)
#define OGR_L_GetFeatureCount (io_gdal_fns()->OGR_L_GetFeatureCount)
#define OGR_L_GetGeomType (io_gdal_fns()->OGR_L_GetGeomType)
#define OGR_L_GetGeometryColumn (io_gdal_fns()->OGR_L_GetGeometryColumn)
#define OGR_L_GetLayerDefn (io_gdal_fns()->OGR_L_GetLayerDefn)
#define OGR_L_GetName (io_gdal_fns()->OGR_L_GetName)
#define OGR_L_GetNextFeature (io_gdal_fns()->OGR_L_GetNextFeature)
#define OGR_L_GetSpatialRef (io_gdal_fns()->OGR_L_GetSpatialRef)
#define OGR_L_ResetReading (io_gdal_fns()->OGR_L_ResetReading)
#define OGR_L_SetFeature (io_gdal_fns()->OGR_L_SetFeature)
#define OSRDestroySpatialReference (io_gdal_fns()->OSRDestroySpatialReference)
#define OSRExportToWkt (io_gdal_fns()->OSRExportToWkt)
#define OSRExportToWktEx (io_gdal_fns()->OSRExportToWktEx)
#define OSRGetAuthorityCode (io_gdal_fns()->OSRGetAuthorityCode)
#define OSRGetAuthorityName (io_gdal_fns()->OSRGetAuthorityName)
#define OSRGetName (io_gdal_fns()->OSRGetName)
#define OSRNewSpatialReference (io_gdal_fns()->OSRNewSpatialReference)
#define OSRSetAxisMappingStrategy (io_gdal_fns()->OSRSetAxisMappingStrategy)
#define OSRSetFromUserInput (io_gdal_fns()->OSRSetFromUserInput)
#define VSIFree (io_gdal_fns()->VSIFree)
#define proj_as_wkt (io_proj_fns()->proj_as_wkt)
#define proj_clone (io_proj_fns()->proj_clone)
#define proj_context_create (io_proj_fns()->proj_context_create)
#define proj_context_destroy (io_proj_fns()->proj_context_destroy)
#define proj_context_errno_string (io_proj_fns()->proj_context_errno_string)
#define proj_coord (io_proj_fns()->proj_coord)
#define proj_create (io_proj_fns()->proj_create)
#define proj_create_crs_to_crs_from_pj (io_proj_fns()->proj_create_crs_to_crs_from_pj)
#define proj_crs_get_coordinate_system (io_proj_fns()->proj_crs_get_coordinate_system)
#define proj_crs_get_geodetic_crs (io_proj_fns()->proj_crs_get_geodetic_crs)
#define proj_crs_get_sub_crs (io_proj_fns()->proj_crs_get_sub_crs)
#define proj_cs_get_axis_info (io_proj_fns()->proj_cs_get_axis_info)
#define proj_destroy (io_proj_fns()->proj_destroy)
#define proj_errno (io_proj_fns()->proj_errno)
#define proj_errno_reset (io_proj_fns()->proj_errno_reset)
#define proj_factors (io_proj_fns()->proj_factors)
#define proj_get_id_auth_name (io_proj_fns()->proj_get_id_auth_name)
#define proj_get_id_code (io_proj_fns()->proj_get_id_code)
#define proj_get_source_crs (io_proj_fns()->proj_get_source_crs)
#define proj_get_type (io_proj_fns()->proj_get_type)
#define proj_identify (io_proj_fns()->proj_identify)
#define proj_int_list_destroy (io_proj_fns()->proj_int_list_destroy)
#define proj_is_crs (io_proj_fns()->proj_is_crs)
#define proj_is_equivalent_to_with_ctx (io_proj_fns()->proj_is_equivalent_to_with_ctx)
#define proj_list_destroy (io_proj_fns()->proj_list_destroy)
#define proj_list_get (io_proj_fns()->proj_list_get)
#define proj_list_get_count (io_proj_fns()->proj_list_get_count)
#define proj_log_func (io_proj_fns()->proj_log_func)
#define proj_log_level (io_proj_fns()->proj_log_level)
#define proj_normalize_for_visualization (io_proj_fns()->proj_normalize_for_visualization)
#define proj_torad (io_proj_fns()->proj_torad)
#define proj_trans (io_proj_fns()->proj_trans)
#define proj_trans_generic (io_proj_fns()->proj_trans_generic)
#endif /* IO_LAZY_NO_REDIRECT */

#endif /* TRS_GDAL_LAZY_H */
