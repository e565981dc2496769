# Install the axiscal daemon as a Windows service with NSSM (https://nssm.cc), beside
# the MMI. Run in an elevated PowerShell from the directory holding this script:
#
#   .\install-daemon-service.ps1 -Axiscal "C:\axiscal\venv\Scripts\axiscal.exe"
#
# Why NSSM: sc.exe can only register programs that speak the Windows service protocol;
# axiscal.exe (a Python console script) does not. NSSM wraps it, restarts it on failure, stops it with Ctrl+C
# (the daemon's clean stop: runs end "interrupted" and resumable, the axis is halted)
# and captures its output into rotated log files.
param(
    [string]$Axiscal = "C:\axiscal\venv\Scripts\axiscal.exe",
    [string]$Config = "C:\ProgramData\axiscal\cell.toml",
    [string]$DataDir = "C:\ProgramData\axiscal\data",
    [string]$LogDir = "C:\ProgramData\axiscal\logs",
    [string]$Nssm = "nssm.exe",
    [string]$Name = "axiscal-daemon"
)
$ErrorActionPreference = "Stop"
New-Item -ItemType Directory -Force -Path $DataDir, $LogDir | Out-Null

& $Nssm install $Name $Axiscal "daemon" "--config" $Config "--data-dir" $DataDir
& $Nssm set $Name DisplayName "axiscal acquisition daemon"
& $Nssm set $Name Description "ISO 230-2 calibration cell: motion, interferometer, job queue on Zenoh (loopback)."
& $Nssm set $Name AppDirectory $DataDir
& $Nssm set $Name Start SERVICE_AUTO_START
# Clean stop first (Ctrl+C), then give the halt 30 s before NSSM terminates the process.
& $Nssm set $Name AppStopMethodConsole 30000
& $Nssm set $Name AppStopMethodWindow 0
& $Nssm set $Name AppStopMethodThreads 0
# Restart on failure after 5 s; exit status 2 (configuration mistake) stops for good.
& $Nssm set $Name AppExit Default Restart
& $Nssm set $Name AppExit 2 Exit
& $Nssm set $Name AppRestartDelay 5000
& $Nssm set $Name AppStdout (Join-Path $LogDir "axiscal-daemon.log")
& $Nssm set $Name AppStderr (Join-Path $LogDir "axiscal-daemon.log")
& $Nssm set $Name AppRotateFiles 1
& $Nssm set $Name AppRotateOnline 1
& $Nssm set $Name AppRotateBytes 10485760
& $Nssm set $Name AppEnvironmentExtra "PYTHONUNBUFFERED=1"
# A dedicated low-privilege account is better than LocalSystem: create "axiscal" and run
#   nssm set axiscal-daemon ObjectName .\axiscal <password>
# then grant it modify rights on $DataDir and $LogDir, and read rights on $Config.

& $Nssm start $Name
Write-Host "installed $Name; logs in $LogDir; 'nssm edit $Name' to change it"
