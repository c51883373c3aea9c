"""ArduCopter 4.6 message layouts, used when writing frames that bring no format of their own.

The layouts (type id, format characters, column labels, FMTU unit and multiplier ids) are those
an ArduCopter 4.6.2 build writes (LOGFORMAT.md section 2). ATT is the 4.6 float layout
(``QffffffB``, degrees as float32, no ErrRP/ErrYaw), not the <= 4.5 centidegree ``c``/``C``
one: simulated attitudes are then stored without 0.01 deg quantisation. PSCN/PSCE/PSCD carry
the leading ``DP*`` desired-position column of 4.6.

:data:`STANDARD_FORMATS` maps name -> :class:`~flightlog.log.MessageFormat` with unit labels and
multipliers resolved through :data:`UNIT_LABELS` and :data:`MULTIPLIER_VALUES` (the UNIT and
MULT tables 4.6 writes).
"""

from __future__ import annotations

from flightlog.formats.dfformat import FMT_COLUMNS, FMT_FORMAT, FMT_TYPE, payload_size
from flightlog.log import MessageFormat

#: UNIT id -> label, as ArduPilot 4.6 writes them
UNIT_LABELS: dict[str, str] = {
    "-": "", "?": "UNKNOWN", "A": "A", "a": "Ah", "d": "deg", "b": "B", "B": "B/s",
    "k": "deg/s", "D": "deglatitude", "e": "deg/s/s", "E": "rad/s", "G": "Gauss",
    "h": "degheading", "i": "A.s", "J": "W.s", "l": "l", "L": "rad/s/s", "m": "m", "n": "m/s",
    "o": "m/s/s", "O": "degC", "%": "%", "S": "satellites", "s": "s", "t": "N.m", "q": "rpm",
    "r": "rad", "U": "deglongitude", "u": "ppm", "v": "V", "P": "Pa", "w": "Ohm", "W": "Watt",
    "X": "W.h", "y": "l/s", "Y": "us", "z": "Hz", "#": "instance",
}

#: MULT id -> multiplier (``-`` = no multiplier, written as 0 by ArduPilot)
MULTIPLIER_VALUES: dict[str, float | None] = {
    "-": None, "?": 1.0, "2": 1e2, "1": 1e1, "0": 1.0, "A": 1e-1, "B": 1e-2, "C": 1e-3,
    "D": 1e-4, "E": 1e-5, "F": 1e-6, "G": 1e-7, "I": 1e-9, "!": 3.6, "/": 3600.0,
}

UNIT_TYPE, MULT_TYPE, FMTU_TYPE = 119, 120, 118

# name, type id, format, columns, FMTU unit ids, FMTU multiplier ids
_LAYOUTS: tuple[tuple[str, int, str, str, str, str], ...] = (
    ("UNIT", UNIT_TYPE, "QbZ", "TimeUS,Id,Label", "s--", "F--"),
    ("MULT", MULT_TYPE, "Qbd", "TimeUS,Id,Mult", "s--", "F--"),
    ("FMTU", FMTU_TYPE, "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---"),
    ("PARM", 32, "QNff", "TimeUS,Name,Value,Default", "s---", "F---"),
    ("MSG", 59, "QZ", "TimeUS,Message", "s-", "F-"),
    ("VER", 206, "QBHBBBBIZHBB", "TimeUS,BT,BST,Maj,Min,Pat,FWT,GH,FWS,APJ,BU,FV",
     "s-----------", "F-----------"),
    ("MODE", 122, "QMBB", "TimeUS,Mode,ModeNum,Rsn", "s---", "F---"),
    ("EV", 181, "QB", "TimeUS,Id", "s-", "F-"),
    ("ARM", 186, "QBIBB", "TimeUS,ArmState,ArmChecks,Forced,Method", "s----", "F----"),
    ("ERR", 184, "QBB", "TimeUS,Subsys,ECode", "s--", "F--"),
    ("ATT", 72, "QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF",
     "sddddhh-", "F000000-"),
    ("RATE", 75, "Qfffffffffffff", "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut,AOutSlew",
     "skk-kk-kk-oo--", "F?????????BB--"),
    ("PSCN", 188, "Qfffffffff", "TimeUS,DPN,TPN,PN,DVN,TVN,VN,DAN,TAN,AN", "smmmnnnooo", "F000000000"),
    ("PSCE", 189, "Qfffffffff", "TimeUS,DPE,TPE,PE,DVE,TVE,VE,DAE,TAE,AE", "smmmnnnooo", "F000000000"),
    ("PSCD", 190, "Qfffffffff", "TimeUS,DPD,TPD,PD,DVD,TVD,VD,DAD,TAD,AD", "smmmnnnooo", "F000000000"),
    ("CTUN", 0, "Qffffffefffhh", "TimeUS,ThI,ABst,ThO,ThH,DAlt,Alt,BAlt,DSAlt,SAlt,TAlt,DCRt,CRt",
     "s----mmmmmmnn", "F----00B000BB"),
    ("RCOU", 62, "QHHHHHHHHHHHHHH", "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14",
     "sYYYYYYYYYYYYYY", "F--------------"),
    ("BAT", 88, "QBfffffcfBBB", "TimeUS,Inst,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct,H,SH",
     "s#vvAaXOw%-%", "F-000C0?0000"),
    ("GPS", 94, "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
     "s#-s-S-DUmnhnh-", "F--C-0BGGB000--"),
    ("IMU", 163, "QBffffffIIfBBHH", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
     "s#EEEooo--O--zz", "F-000000-----00"),
    ("BARO", 64, "QBfffcfIffB", "TimeUS,I,Alt,AltAMSL,Press,Temp,CRt,SMS,Offset,GndTemp,Health",
     "s#mmPOnsmO-", "F-000B0C?0-"),
    ("POS", 74, "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt", "sDUmmm", "FGG000"),
    ("XKF1", 44, "QBccCfffffffccce", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
     "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB"),
)


def _make(name: str, type_id: int, fmt: str, columns: str, unit_ids: str, mult_ids: str) -> MessageFormat:
    cols = tuple(columns.split(","))
    instance = next((c for c, u in zip(cols, unit_ids) if u == "#"), None)
    return MessageFormat(
        name=name,
        type_id=type_id,
        format=fmt,
        columns=cols,
        length=3 + payload_size(fmt),
        units=tuple(UNIT_LABELS.get(u, "") for u in unit_ids),
        multipliers=tuple(MULTIPLIER_VALUES.get(m) for m in mult_ids),
        instance_column=instance,
    )


FMT_MESSAGE = MessageFormat(name="FMT", type_id=FMT_TYPE, format=FMT_FORMAT, columns=FMT_COLUMNS,
                            length=3 + payload_size(FMT_FORMAT))

#: name -> MessageFormat (ArduCopter 4.6 layouts)
STANDARD_FORMATS: dict[str, MessageFormat] = {row[0]: _make(*row) for row in _LAYOUTS}

#: name -> (FMTU unit ids, FMTU multiplier ids) exactly as 4.6 writes them
STANDARD_FMTU: dict[str, tuple[str, str]] = {row[0]: (row[4], row[5]) for row in _LAYOUTS}
